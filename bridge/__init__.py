"""Couples the cellular planner to the flying aircraft.

Frames, the closed loop, sensing, scenarios, outputs and the CLI live here.
"""
