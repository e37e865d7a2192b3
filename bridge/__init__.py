"""Couples the cellular planner to the flying aircraft; the only package that knows both.

Rooms (subpackages, or single modules), each with one job: ``frames`` (conventions), ``process``
(stop signals), ``config``, ``build``, ``loop`` (compute), ``outputs`` (write), ``validation``,
``env``, ``views``, ``runners``, ``studies``, ``cli``. Which other rooms each may import is listed
per room in docs/architecture.md (and held by ``tests/test_layering.py``); no two rooms import
each other.
"""
