"""Make ``bumps.npz``: the synthetic DEM used by the single-wheel and vehicle case 3 scenarios.

The paper's terrain data (its figure 5) is not published, so this file makes a
terrain of the same kind: smooth synthetic elevation data on a regular grid,
interpolated by the library with a bicubic spline.

Grid: x from -3 to 3 m, y from -2 to 6 m, spacing 0.1 m (61 x 81 points).
Height: two Gaussian bumps (+6 cm at (0.8, 1.5), -5 cm at (-0.7, 2.5)), a
gentle wave 0.04 sin(0.9 x) cos(0.7 y) and a twist 0.01 x y, so that
f_x f_y != 0 almost everywhere (the Monge parametrisation is not orthogonal).
Largest curvature about 0.3 1/m, far from the wheel's 1/(r1 + r2) = 3.3 1/m.

Run ``python problems/make_bumps.py`` to rebuild the file (deterministic).
"""
from pathlib import Path

import numpy as np


def bumps(x, y):
    return (0.06 * np.exp(-((x - 0.8) ** 2 + (y - 1.5) ** 2) / 0.5)
            - 0.05 * np.exp(-((x + 0.7) ** 2 + (y - 2.5) ** 2) / 0.6)
            + 0.04 * np.sin(0.9 * x) * np.cos(0.7 * y)
            + 0.01 * x * y)


def main(path=Path(__file__).with_name("bumps.npz")):
    x = np.linspace(-3.0, 3.0, 61)
    y = np.linspace(-2.0, 6.0, 81)
    X, Y = np.meshgrid(x, y, indexing="ij")
    np.savez(path, x=x, y=y, z=bumps(X, Y))
    return path


if __name__ == "__main__":
    print(main())
