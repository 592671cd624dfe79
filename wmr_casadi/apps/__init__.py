"""What a user runs: the ``wmr`` command line, sweeps, the design comparison.

Layer 7 (top): the only layer that prints or picks exit codes.
"""
