"""wmr-casadi: kinematics of wheeled mobile robots with toroidal wheels on uneven terrain."""
__version__ = "0.1.0"
