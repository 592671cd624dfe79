"""Figures and animations drawn from numpy arrays (matplotlib).

Layer 1: imports only the base; knows trajectories and plans only by their attributes.
"""
