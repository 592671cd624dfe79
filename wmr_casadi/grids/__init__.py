"""Height grids as numpy arrays: DEM files (read and write), numpy B-spline fits, seeded random terrains.

Layer 1: imports only the base (:mod:`wmr_casadi.errors`, :mod:`wmr_casadi.progress`); no CasADi.
"""
