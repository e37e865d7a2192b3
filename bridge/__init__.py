"""Couples the cellular planner to the flying aircraft: frames, closed loop, scenarios, outputs, CLI."""
