format: cubreach-color-database
version: 2
