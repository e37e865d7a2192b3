"""Scenario files: the schema and loading only (pydantic; no JSBSim, CasADi or torch)."""
