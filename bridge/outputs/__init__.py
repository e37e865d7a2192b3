"""What a run leaves: run folders, flight records and tables, and the one ``steps_to``."""
