format: cubreach-color-database
version: 1
colors: []
