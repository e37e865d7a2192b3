"""Couples the cellular planner to the flying aircraft; the only package that knows both.

Subpackages, each with one job (an arrow is "may import"; nothing imports upwards):
``frames`` (conventions) <- ``process`` (stop signals) <- ``config`` <- ``build`` <- ``loop``
(compute) <- ``outputs`` (write) <- ``env`` <- ``views`` <- ``runners`` <- ``studies`` <- ``cli``.
"""
