"""The cellular world of Yang, Minai and Polycarpou (2007) and its search algorithms.

Pure numpy/torch computation: imports nothing from ``flight`` or ``bridge``.
"""
