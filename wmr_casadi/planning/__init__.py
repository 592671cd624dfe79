"""Slip-free motion planning under joint limits: settings, the collocation transcription, the planner.

Layer 5: imports the layers below.
"""
