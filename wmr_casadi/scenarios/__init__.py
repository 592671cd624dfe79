"""Scenario files (TOML): the schema toolkit, the shared sections, the wheel, vehicle and planning readers.

Layer 6: imports the layers below; the only layer that reads scenario files.
"""
