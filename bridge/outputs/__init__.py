"""What a run leaves: run folders, flight records and tables (``steps_to`` is in planner)."""
