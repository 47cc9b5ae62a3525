"""Arrays read from ``.npy`` files (``obstacle.mask_file``, ``initial.file``), checked before use."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from chuteflow.errors import ConfigError


def load_npy(path: str | Path, *, key: str, shape: tuple[int, int]) -> np.ndarray:
    """A 2-D numeric array of ``shape`` from a ``.npy`` file (no pickles, no archives, no
    structured, text or complex dtypes), or a one-line :class:`ConfigError` naming ``key``."""
    where = f"{key} = '{path}'"
    if Path(path).exists() and not Path(path).is_file():  # a FIFO or a device would block or never end
        raise ConfigError(f"{where}: is not a regular file")
    try:
        a = np.load(Path(path), allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, UnicodeError) as exc:
        raise ConfigError(f"{where}: cannot be read as a .npy array ({exc.__class__.__name__})") from None
    if not isinstance(a, np.ndarray):  # np.load gives an NpzFile for an .npz archive
        if hasattr(a, "close"):
            a.close()
        raise ConfigError(f"{where}: is an .npz archive; give a .npy file of one array")
    if a.dtype.names is not None or a.dtype.kind not in "biuf":
        raise ConfigError(f"{where}: has dtype {a.dtype}; a boolean, integer or float array is needed")
    if a.size == 0:
        raise ConfigError(f"{where}: is empty (shape {a.shape}); the grid (ny, nx) = {shape} is needed")
    if a.shape != shape:
        raise ConfigError(f"{where}: shape {a.shape} does not match the grid (ny, nx) = {shape}")
    return a


def as_mask(a: np.ndarray, *, key: str, path) -> np.ndarray:
    """A solid mask from a boolean array or an integer one holding only 0 and 1."""
    if a.dtype.kind == "b":
        return a.astype(bool)
    if a.dtype.kind in "iu":
        bad = (a != 0) & (a != 1)
        if not bad.any():
            return a.astype(bool)
        j, i = np.argwhere(bad)[0]
        raise ConfigError(f"{key} = '{path}': holds {a[j, i]} at (y={j}, x={i}); a mask holds only 0 and 1")
    raise ConfigError(f"{key} = '{path}': has dtype {a.dtype}; a mask is a boolean array or 0/1 integers")
