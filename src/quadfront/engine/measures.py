"""The corner measures the splits and closures judge their quads by (``corner_cross``,
``corner_sines``, ``min_sj``): compiled loops over small batches."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["corner_cross", "corner_sines", "min_sj"]


# The measures the splits and closures judge their quads by. They are not
# geometry.quad_min_sj or quality.per_quad_scaled_jacobian on purpose: a corner with a
# zero-length edge counts 0 here (-1 in quad_min_sj), a sine rounded above 1 is not capped at
# 1, and the lengths are multiplied as |e0| |e1| (quality takes hypot per edge, smoothing
# sqrt(|e0|^2 |e1|^2)): their last bits differ, and these values pick between candidate
# splits, so each keeps the arithmetic its decisions were made with. ``min_sj`` (numba, for
# the many small calls) and ``corner_sines`` (batches of candidates, any shape) compute the
# same numbers.


def corner_cross(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per corner of the rings ``xy`` (..., k, 2): cross(e0, e1) of its incoming edge e0 and
    outgoing edge e1, and |e0| |e1|; each of shape (..., k)."""
    xy = np.asarray(xy, np.float64)
    rings = np.ascontiguousarray(xy).reshape(-1, xy.shape[-2], 2)
    cr, ln = _corner_cross_kernel(rings)
    return cr.reshape(xy.shape[:-1]), ln.reshape(xy.shape[:-1])


def corner_sines(xy: np.ndarray) -> np.ndarray:
    """Sine (scaled Jacobian) of every corner of the rings ``xy`` (..., k, 2), shape (..., k);
    0 at a corner with a zero-length edge."""
    cr, ln = corner_cross(xy)
    return cr / np.maximum(ln, 1e-300)


@njit(cache=True)
def _corner_cross_kernel(rings):
    """``corner_cross`` on rings (m, k, 2): the arithmetic of ``_min_sj_kernel`` (one
    compiled loop, not a dozen numpy calls on the many small batches of the closures)."""
    m, k = rings.shape[0], rings.shape[1]
    cr = np.empty((m, k))
    ln = np.empty((m, k))
    for i in range(m):
        for j in range(k):
            a, c = (j + k - 1) % k, (j + 1) % k
            e0x = rings[i, j, 0] - rings[i, a, 0]
            e0y = rings[i, j, 1] - rings[i, a, 1]
            e1x = rings[i, c, 0] - rings[i, j, 0]
            e1y = rings[i, c, 1] - rings[i, j, 1]
            cr[i, j] = e0x * e1y - e0y * e1x
            ln[i, j] = math.sqrt(e0x * e0x + e0y * e0y) * math.sqrt(e1x * e1x + e1y * e1y)
    return cr, ln


def min_sj(points: np.ndarray, quads: np.ndarray) -> float:
    """Worst corner sine (scaled Jacobian) of ``quads`` (k, 4) over ``points``; a corner
    with a zero-length edge counts as 0."""
    return float(_min_sj_kernel(points, np.asarray(quads, np.int64).reshape(-1, 4)))


@njit(cache=True)
def _min_sj_kernel(points, quads):
    worst = np.inf
    xy = np.empty((4, 2))
    for i in range(quads.shape[0]):
        for k in range(4):
            xy[k, 0] = points[quads[i, k], 0]
            xy[k, 1] = points[quads[i, k], 1]
        worst = min(worst, _ring_worst(xy))
    return worst


@njit(cache=True, inline="always")
def _ring_worst(xy):
    """The worst corner sine of one quad (4, 2), as ``corner_sines``."""
    worst = np.inf
    for j in range(4):
        a, c = (j + 3) % 4, (j + 1) % 4
        e0x = xy[j, 0] - xy[a, 0]
        e0y = xy[j, 1] - xy[a, 1]
        e1x = xy[c, 0] - xy[j, 0]
        e1y = xy[c, 1] - xy[j, 1]
        ln = math.sqrt(e0x * e0x + e0y * e0y) * math.sqrt(e1x * e1x + e1y * e1y)
        w = (e0x * e1y - e0y * e1x) / max(ln, 1e-300)
        if w < worst:
            worst = w
    return worst
