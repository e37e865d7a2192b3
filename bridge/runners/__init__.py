"""Runs that write a run folder: grid-only (the planner's driver) and flown (the closed loop)."""
