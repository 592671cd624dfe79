"""Simulators: the integrator registry (IDAS, CVODES), the compiled model and its run-time lookups,
the checks that stop a run, the single-wheel and vehicle simulators.

Layer 4: imports the layers below.
"""
