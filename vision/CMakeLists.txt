# vision: (added by its issue)
