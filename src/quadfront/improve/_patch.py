"""The numba kernels of the clean-up's checked commit (``edits.Editor.commit``): a patch's
quality, its smoothing with some vertices free, and the one-turn test of their stars."""
from __future__ import annotations


import numpy as np
from numba import njit

from ..geometry import quad_min_sj
from ..geometry import wraps_once_all as _wrap_all
from ..smoothing import _smooth_kernel, _worst_jacobian

__all__ = ["_min_sj_split", "_quality_kernel", "_relax_patch", "_wrap_all"]


@njit(cache=True)
def _quality_kernel(p: np.ndarray, qs: np.ndarray) -> tuple[float, float]:
    worst = 1.0
    tot = 0.0
    for i in range(qs.shape[0]):
        w = quad_min_sj(p[qs[i]])
        tot += w
        worst = min(worst, w)
    return worst, tot / qs.shape[0]


@njit(cache=True)
def _min_sj_split(p: np.ndarray, qs: np.ndarray, n: int) -> tuple[float, float]:
    """(min of ``quad_min_sj`` over the quads ``qs[:n]``, over ``qs[n:]``), 1.0 for none;
    the first smallest as Python's ``min`` takes it."""
    out = np.ones(2)
    for part in range(2):
        lo, hi = (0, n) if part == 0 else (n, qs.shape[0])
        for i in range(lo, hi):
            w = quad_min_sj(p[qs[i]])
            if i == lo or w < out[part]:
                out[part] = w
    return out[0], out[1]


@njit(cache=True)
def _relax_patch(p: np.ndarray, qs: np.ndarray, movable: np.ndarray, iterations: int) -> None:
    """``smoothing.smooth`` of the patch ``qs`` (global vertex ids into ``p``) with only the
    vertices ``movable`` (sorted ids) free, written back into ``p``: the same local numbering
    (sorted ids), incidence, floor and kernel, without the Python set-up."""
    flat = qs.ravel()
    ids = np.unique(flat)
    lq = np.searchsorted(ids, flat)
    nloc = ids.shape[0]
    free = np.zeros(nloc, np.bool_)
    for v in movable:
        j = np.searchsorted(ids, v)
        if j < nloc and ids[j] == v:
            free[j] = True
    if iterations <= 0 or not free.any():
        return
    lp = np.empty((nloc, 2))
    for j in range(nloc):
        lp[j, 0] = p[ids[j], 0]
        lp[j, 1] = p[ids[j], 1]
    inc = np.argsort(lq, kind="mergesort")
    inc_ptr = np.zeros(nloc + 1, np.int64)
    for x in lq:
        inc_ptr[x + 1] += 1
    for j in range(nloc):
        inc_ptr[j + 1] += inc_ptr[j]
    floor = _worst_jacobian(lp, lq)
    _smooth_kernel(lp, lq, inc_ptr, inc, free, iterations, 1e-4, floor)
    for j in range(nloc):
        p[ids[j], 0] = lp[j, 0]
        p[ids[j], 1] = lp[j, 1]
