"""Task files: where the end effector must go, where the base may stand, the budget."""
