"""Read-only consumers of a run's outputs: PNG plots, the 3D track plot and the rerun recording."""
