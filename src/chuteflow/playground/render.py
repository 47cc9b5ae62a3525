"""The live view: a hillshaded depth map of the field as RGBA bytes, cheap enough for 20+ frames
per second at 256x256 on two shared cores.

The shading is computed on the material depth ``Z - B`` rather than on the surface ``Z``: a
tilted base would shade the whole chute one tone, while the depth's relief shows the bumps,
shocks and deposits. Colour: depth through matplotlib's ``cividis`` map (readable by colour-blind
viewers) from 0 to ``scale`` h.u., darkened or lightened by the shade; solid cells dark grey.

Speed: depth (256 levels) and shade (64 levels) index one precomputed table of RGBA words, so a
frame is a gradient, a few float32 operations and one ``take`` (about 1 ms at 256x256).
"""

from __future__ import annotations

import numpy as np

from chuteflow.kernels.fixedpoint import INV_SCALE

SHADES = 64
#: light from the upper left of the screen, 45 degrees above the horizon
_LX, _LY, _LZ = -0.5, -0.5, np.sqrt(0.5)
_SHADE_MIN, _SHADE_MAX = 0.35, 1.35  # brightness factor of a face turned away from / toward the light


def _rgba_word(rgb: np.ndarray) -> np.ndarray:
    rgba = np.concatenate([np.clip(rgb, 0, 255).astype(np.uint8),
                           np.full(rgb.shape[:-1] + (1,), 255, np.uint8)], axis=-1)
    return np.ascontiguousarray(rgba).view("<u4")[..., 0]


def _tables(name: str = "cividis") -> tuple[np.ndarray, np.ndarray]:
    from matplotlib import colormaps

    base = colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255.0
    factor = np.linspace(_SHADE_MIN, _SHADE_MAX, SHADES)
    relief = _rgba_word(base[None, :, :] * factor[:, None, None]).reshape(-1)  # [shade * 256 + depth]
    return relief, _rgba_word(base)


_RELIEF, _FLAT = _tables()
_SOLID = _rgba_word(np.array([58.0, 58.0, 64.0]))


def depth_field(state) -> np.ndarray:
    return (state.height - state.base) * INV_SCALE


def render(state, *, scale: float, mode: str = "relief", exaggeration: float = 2.0) -> np.ndarray:
    """(ny, nx) little-endian uint32 RGBA words of the state: ``mode`` 'relief' (hillshaded
    depth) or 'depth' (the colour map alone)."""
    depth = (state.height - state.base).astype(np.float32) * np.float32(INV_SCALE)
    di = np.clip(depth * np.float32(255.0 / max(scale, 1e-12)), 0, 255).astype(np.intp)
    if mode == "relief":
        gy, gx = np.gradient(depth * np.float32(exaggeration))
        shade = (_LX * -gx + _LY * -gy + _LZ) / np.sqrt(gx * gx + gy * gy + 1.0)
        f = (np.float32(_SHADE_MIN) + np.float32(0.9) * shade - np.float32(_SHADE_MIN)) * np.float32(
            (SHADES - 1) / (_SHADE_MAX - _SHADE_MIN))
        si = np.clip(f, 0, SHADES - 1).astype(np.intp)
        out = _RELIEF.take(si * 256 + di)
    else:
        out = _FLAT.take(di)
    out[state.solid] = _SOLID
    return out
