# sim: (added by its issue)
