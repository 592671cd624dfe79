"""Vehicle models: the description (wheels, mounts, joint chains), input signals, the vehicle's
kinematics graph and placement, and the catalogue of designs.

Layer 3: imports the layers below.
"""
