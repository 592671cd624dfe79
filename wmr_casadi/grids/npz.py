"""numpy's own DEM files: ``.npz`` (arrays ``x``, ``y``, ``z``) and ``.npy`` (the heights alone), read and written."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError, UnreadableFileError, file_path, not_a_file
from .checks import axes_for

__all__ = ["load_dem", "read_npz", "read_npy", "write_npz"]


def load_dem(path: str | Path):
    """Read arrays ``x``, ``y``, ``z`` from an ``.npz`` DEM file, with clear errors.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    x, y, z : ndarray
        The arrays as stored (checked by the caller).

    Raises
    ------
    UnreadableFileError
        Not an archive numpy reads.
    InputError
        A missing file, a single array, missing or unreadable arrays.
    """
    path = file_path(path, "DEM file")
    src = f"DEM file {str(path)!r}"
    if not path.is_file():
        raise not_a_file(path, src)
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as exc:  # numpy raises OSError, ValueError, BadZipFile... for bad files
        reason = f"is not a readable .npz file: {exc}"
        raise UnreadableFileError(f"{src} {reason}", path=path, reason=reason) from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise InputError(f"{src} holds a single array; it must be an .npz with arrays x, y, z")
    with data:
        missing = [k for k in ("x", "y", "z") if k not in data.files]
        if missing:
            raise InputError(f"{src} lacks the array(s) {missing}; it has {data.files}")
        try:
            return data["x"], data["y"], data["z"]
        except Exception as exc:  # a damaged member: zlib, zipfile and format errors
            reason = f"cannot read its arrays: {exc}"
            raise UnreadableFileError(f"{src}: {reason}", path=path, reason=reason) from None


def read_npz(path: Path, src: str, axes):
    """The ``.npz`` reader of the registry (:data:`wmr_casadi.grids.files.READERS`); ``axes`` unused."""
    return load_dem(path)


def read_npy(path: Path, src: str, axes):
    """Heights ``z`` (nx, ny) from a ``.npy`` file, on the caller's ``axes`` (:func:`~.checks.axes_arg`).

    Raises
    ------
    UnreadableFileError
        Not a file numpy reads.
    InputError
        No axes given, not one 2-D array, axes that do not fit it.
    """
    if axes is None:
        raise InputError(f"{src}: a .npy file holds only the heights z (nx, ny); give its axes as `origin` "
                         f"and `spacing` (scenario keys too) or as arrays `x` and `y`")
    try:
        z = np.load(path, allow_pickle=False)
    except Exception as exc:  # numpy raises ValueError, OSError, ... for bad files
        reason = f"not a readable .npy file: {exc}"
        raise UnreadableFileError(f"{src}: {reason}", path=path, reason=reason) from None
    if not isinstance(z, np.ndarray) or z.ndim != 2:
        raise InputError(f"{src}: must hold one 2-D array z (nx, ny), got "
                         f"{'an archive' if not isinstance(z, np.ndarray) else f'shape {z.shape}'}")
    x, y = axes_for(axes, z.shape, src)
    return x, y, z


def write_npz(path: Path, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> None:
    """Write the arrays ``x``, ``y``, ``z`` (checked by the caller) as an ``.npz`` file."""
    np.savez(path, x=x, y=y, z=z)
