"""Small helpers the layer modules share: plane vectors, the cells' scaled Jacobian, places."""
from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from ..topology import boundary_vertex_mask, valence

#: Every corner of a split quad has a scaled Jacobian above this, or above half its input
#: quad's worst when that is smaller (strictly convex and counter-clockwise either way).
MIN_SCALED_JACOBIAN = 1e-3


def rot(u: np.ndarray, phi: float) -> np.ndarray:
    """``u`` turned counter-clockwise by ``phi``."""
    c, s = math.cos(phi), math.sin(phi)
    return np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])


def angle(u: np.ndarray, v: np.ndarray) -> float:
    """Counter-clockwise angle from u to v in (-pi, pi]."""
    return math.atan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1])


def unit(v: np.ndarray) -> np.ndarray:
    return v / math.hypot(v[0], v[1])


def min_sj(xy: np.ndarray) -> np.ndarray:
    """Worst corner scaled Jacobian per quad, ``xy`` ``(m, 4, 2)``.

    The arithmetic of `quality.per_quad_scaled_jacobian`, except at a zero-length edge: -1
    here (0 there), so that a degenerate cell ranks below every inverted one where template
    (d)'s layouts are compared and where a band's quads are compared with the quads they
    replace.
    """
    e = np.roll(xy, -1, axis=1) - xy               # e[i] = p[i+1] - p[i]
    f = np.roll(e, 1, axis=1)                      # p[i] - p[i-1]
    cross = f[..., 0] * e[..., 1] - f[..., 1] * e[..., 0]
    ln = np.hypot(e[..., 0], e[..., 1])
    denom = ln * np.roll(ln, 1, axis=1)
    sj = np.where(denom > 0, cross / np.where(denom > 0, denom, 1.0), -1.0)
    return sj.min(axis=1)


def fmt_xy(p: Iterable[float]) -> str:
    """A point for a message: ``(x, y)`` to six significant digits."""
    x, y = p
    return f"({x:.6g}, {y:.6g})"


def interior_ep_count(quads: np.ndarray, n: int) -> int:
    """Interior vertices of valence other than 4 (the DESIGN.md EP definition)."""
    if len(quads) == 0:
        return 0
    val = valence(quads, n)
    bnd = boundary_vertex_mask(quads, n)
    return int(np.count_nonzero((val > 0) & ~bnd & (val != 4)))
