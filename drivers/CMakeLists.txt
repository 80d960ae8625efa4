# drivers: (added by its issue)
