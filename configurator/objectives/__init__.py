"""What a task can minimise or limit: the one registry (``_registry``), read by every stage after the task."""
