"""Surfaces, terrains and the wheel/terrain contact (Montana's equations) as CasADi expression graphs.

Layer 2: imports the base and :mod:`wmr_casadi.grids`.
"""
