"""Aircraft that fly: JSBSim models, CasADi reference trajectories, tracking guidance, envelopes.

Imports nothing from ``planner`` or ``bridge``.
"""
