# control: (added by its issue)
