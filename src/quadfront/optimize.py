"""Max-min optimisation of the worst quads: free vertices move to raise the worst scaled
Jacobian (or squareness R^s) of their quads, never lowering a star's worst.

``optimize_worst`` (a compass pattern search, numba) runs after smoothing in the
post-processing pipeline, inside re-meshed patches and around an untangled loop closure.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .geometry import quad_rs
from .topology import boundary_vertex_mask
from .smoothing import (
    STAR_AX,
    STAR_AY,
    STAR_COLS,
    corner_jacobian,
    corner_scaled_jacobian,
    gather_star,
    incidence,
    prepare,
    scaled_jacobian_min,
    star_candidates,
)

__all__ = ["fixed_corner_bound", "optimize_worst"]

_OPT_DIRS = 16          # compass directions of the pattern search
_OPT_STEP0 = 0.25       # first step, relative to the vertex's local edge length
_OPT_STEP_MIN = 1e-4    # smallest step, relative likewise
_OPT_ITERS = 80         # pattern-search moves per vertex visit
_OPT_EDGE = 0.1         # no edge of a star shrinks below min(its shortest, this * local length)
_OPT_ASPECT = 8.0       # no quad of a star stretches beyond max(the star's first worst aspect, this)


def optimize_worst(
    points: np.ndarray,
    quads: np.ndarray,
    fixed: np.ndarray | None = None,
    *,
    threshold: float = 0.4,
    rings: int = 2,
    sweeps: int = 30,
    target: float = 0.5,
    key: str = "sj",
    sj_keep: float = 0.4,
) -> tuple[np.ndarray, int]:
    """Raise the quads whose scaled Jacobian is below ``threshold`` by max-min vertex moves.

    ``key="rs"`` raises the quads' squareness R^s (paper eq. 11: angles and edge-length
    ratio) the same way instead, no move taking a star's worst scaled Jacobian below
    min(its own, ``sj_keep``).

    The free vertices within ``rings`` vertex rings of those quads (not ``fixed``, their quads
    closing one fan around them) are visited Gauss-Seidel. Each starts from the best of its
    Laplacian and angle-based positions (full and half steps) and goes on by a compass
    pattern search (16 directions turned a little every sweep, steps from a quarter of its
    local edge length down to 1e-4 of it). The key of a position is the worst scaled Jacobian
    over all corners of the vertex's quads, ties going to the smaller penalty
    sum((target - sj)^2) over the corners below ``target`` (when the worst corner is held by
    another vertex too, easing its neighbours lets that vertex move next). A position is
    taken only when its worst is no lower than the current one and no edge of the star gets
    shorter than min(its shortest, 0.1 local lengths); a vertex moves only when the worst grows
    or the penalty drops by 0.1 %, and is visited again only when a vertex of its quads moved.
    So the worst scaled Jacobian of each star, hence of the mesh, never decreases, and since
    a moved star keeps filling its fixed outer polygon with convex quads, a valid mesh stays
    valid. Quads with a corner no move can change (its vertex and both neighbours
    immovable) under the threshold are left out; the second ring is used only around the
    quads still below it. Everything is relative to the local edge length, so scale and
    offset do not matter. Returns (new points, number of quads below the threshold that
    ended above it).
    """
    if key not in ("sj", "rs"):
        raise ValueError(f"key must be 'sj' or 'rs', got {key!r}")
    pts, qs, movable = prepare(points, quads, fixed)
    if len(qs) == 0:
        return pts, 0
    rs = key == "rs"

    def measure(p):
        if rs:
            from .quality import per_quad_rs

            return per_quad_rs(p, qs)
        return scaled_jacobian_min(p, qs)

    n = len(pts)
    bad0 = measure(pts) < threshold
    if not bad0.any():
        return pts, 0
    movable &= ~boundary_vertex_mask(qs, n)
    # a corner whose three vertices all stay put bounds its quad: skip the hopeless quads
    bad0 &= fixed_corner_bound(pts, qs, movable, rs) >= threshold
    if not bad0.any():
        return pts, 0
    inc_ptr, inc = incidence(qs, n)
    qf = qs.ravel()
    bad = bad0
    for ring in range(1, rings + 1):
        sel = np.zeros(n, dtype=bool)
        sel[qs[bad].ravel()] = True
        for _ in range(ring - 1):
            sel[qs[sel[qs].any(axis=1)].ravel()] = True
        order = np.flatnonzero(sel & movable).astype(np.int64)
        if len(order):
            _optimize_kernel(pts, qf, inc_ptr, inc, order, int(sweeps), float(target), rs,
                             float(sj_keep))
        bad = measure(pts) < threshold
        if not bad.any():
            break
    return pts, int((bad0 & ~bad).sum())


def fixed_corner_bound(pts: np.ndarray, qs: np.ndarray, movable: np.ndarray,
                        rs: bool = False, chunk: int | None = None) -> np.ndarray:
    """Per quad, the worst scaled Jacobian of its corners that no vertex move changes (their
    vertex and both neighbours immovable); +inf when every corner can change. ``rs``: the
    bound such a corner of angle t puts on R^s instead, cbrt(min(t, 90) / 90 (2 - max(t,
    90) / 90)). Computed ``chunk`` (default ``quality.QUAD_CHUNK``) quads at a time (per quad:
    the same values)."""
    if chunk is None:
        from .quality import QUAD_CHUNK as chunk
    if len(qs) > chunk:
        return np.concatenate([fixed_corner_bound(pts, qs[s:s + chunk], movable, rs, chunk)
                               for s in range(0, len(qs), chunk)])
    if rs:
        from .quality import _corner_angles, _corners

        t = _corner_angles(*_corners(pts, qs)[:2]).T / 90.0     # (m, 4), in right angles
        bound = np.cbrt(np.clip(np.minimum(t, 1.0) * (2.0 - np.maximum(t, 1.0)), 0.0, None))
    else:
        bound = corner_scaled_jacobian(pts, qs)
    m = movable[qs]
    still = ~(m | np.roll(m, 1, axis=1) | np.roll(m, -1, axis=1))
    return np.where(still, bound, np.inf).min(axis=1)


_REJECTED = (-np.inf, np.inf, 0.0, np.inf, -np.inf)
"""What ``_star_eval`` returns for a position stopped early: refused by every test."""


@njit(cache=True)
def _star_eval(
    pts: np.ndarray, qf: np.ndarray, inc: np.ndarray, lo: int, k: int, v: int, dx: float,
    dy: float, target: float, cx: np.ndarray, cy: np.ndarray, cq: np.ndarray,
    rs: bool = False, bail: float = -np.inf, e_min: float = 0.0, a_cap: float = np.inf,
    s_min: float = -np.inf, probe: int = -1,
) -> tuple[float, float, float, float, float, int]:
    """(key, penalty, shortest edge, worst aspect ratio, worst scaled Jacobian) of the quads
    of v with v displaced by (dx, dy); coordinates relative to v. The key is the worst scaled
    Jacobian over the corners and the penalty the sum of (target - scaled Jacobian)^2 over
    those below ``target``; with ``rs`` both are taken over the quads' squareness R^s
    (paper eq. 11, ``geometry.quad_rs``; ``cq`` a (4, 2) scratch) instead.

    The evaluation stops early, returning ``_REJECTED``, once the position cannot be taken:
    after a quad the key so far is below ``bail``, the shortest edge below ``e_min``, the
    worst aspect ratio above ``a_cap`` or the worst scaled Jacobian below ``s_min`` (each
    only gets worse with more quads, so the full evaluation would be refused too). The quad
    ``probe`` (0..k-1; -1: none), the one that stopped the last evaluation, is tested alone
    first (``_probe_refuses``): the same refusal, found without the quads before it. The last
    value is the quad that stopped the evaluation (-1: none)."""
    if probe >= 0 and _probe_refuses(pts, qf, inc[lo + probe], v, dx, dy, cx, cy, cq, rs, bail,
                                     e_min, a_cap, s_min):
        return _REJECTED + (probe,)
    vx, vy = pts[v, 0], pts[v, 1]
    worst = np.inf
    pen = 0.0
    emin = np.inf
    amax = 1.0
    rworst = np.inf
    rpen = 0.0
    for i in range(k):
        _gather(pts, qf, inc[lo + i], v, vx, vy, dx, dy, cx, cy)
        qlo, qhi = np.inf, 0.0
        for j in range(4):
            jp, jn = (j + 3) % 4, (j + 1) % 4
            ex, ey = cx[j] - cx[jp], cy[j] - cy[jp]
            fx, fy = cx[jn] - cx[j], cy[jn] - cy[j]
            le, lf = ex * ex + ey * ey, fx * fx + fy * fy
            sj = corner_jacobian(ex, ey, fx, fy, le, lf)
            worst = min(worst, sj)
            emin = min(emin, lf)
            qlo, qhi = min(qlo, lf), max(qhi, lf)
            if sj < target:
                pen += (target - sj) * (target - sj)
        if qlo > 0.0:
            amax = max(amax, math.sqrt(qhi / qlo))
        else:
            amax = np.inf
        if rs:
            for j in range(4):
                cq[j, 0], cq[j, 1] = cx[j], cy[j]
            r = quad_rs(cq)
            rworst = min(rworst, r)
            if r < target:
                rpen += (target - r) * (target - r)
            if rworst < bail:
                return _REJECTED + (i,)
        elif worst < bail:
            return _REJECTED + (i,)
        if amax > a_cap or worst < s_min or math.sqrt(emin) < e_min:
            return _REJECTED + (i,)
    if rs:
        return rworst, rpen, math.sqrt(emin), amax, worst, -1
    return worst, pen, math.sqrt(emin), amax, worst, -1


@njit(cache=True, inline="always")
def _gather(pts, qf, f, v, vx, vy, dx, dy, cx, cy):
    """The corners of the quad of corner slot ``f`` relative to v at (vx, vy), v displaced by
    (dx, dy), into ``cx``, ``cy`` (the one copy ``_star_eval`` and ``_probe_refuses`` share)."""
    base = f - f % 4
    for j in range(4):
        o = qf[base + j]
        if o == v:
            cx[j], cy[j] = dx, dy
        else:
            cx[j], cy[j] = pts[o, 0] - vx, pts[o, 1] - vy


@njit(cache=True)
def _probe_refuses(pts, qf, f, v, dx, dy, cx, cy, cq, rs, bail, e_min, a_cap, s_min) -> bool:
    """Whether the quad of corner slot ``f`` alone, v displaced by (dx, dy), fails one of
    ``_star_eval``'s tests (its own key, shortest edge, aspect ratio or worst scaled Jacobian,
    computed as there: the star's are no better)."""
    _gather(pts, qf, f, v, pts[v, 0], pts[v, 1], dx, dy, cx, cy)
    worst = np.inf
    qlo, qhi = np.inf, 0.0
    for j in range(4):
        jp, jn = (j + 3) % 4, (j + 1) % 4
        ex, ey = cx[j] - cx[jp], cy[j] - cy[jp]
        fx, fy = cx[jn] - cx[j], cy[jn] - cy[j]
        le, lf = ex * ex + ey * ey, fx * fx + fy * fy
        worst = min(worst, corner_jacobian(ex, ey, fx, fy, le, lf))
        qlo, qhi = min(qlo, lf), max(qhi, lf)
    amax = math.sqrt(qhi / qlo) if qlo > 0.0 else np.inf
    if rs:
        for j in range(4):
            cq[j, 0], cq[j, 1] = cx[j], cy[j]
        if quad_rs(cq) < bail:
            return True
    elif worst < bail:
        return True
    return amax > a_cap or worst < s_min or math.sqrt(qlo) < e_min


@njit(cache=True)
def _opt_better(w: float, pn: float, w_ref: float, pn_ref: float) -> bool:
    """Whether (worst, penalty) beats the reference: a larger worst, or the same worst and a
    smaller penalty (which gives the neighbours room when the worst itself is stuck)."""
    return w > w_ref + 1e-9 or (w >= w_ref and pn < pn_ref - 1e-15)


@njit(cache=True)
def _optimize_kernel(
    pts: np.ndarray, qf: np.ndarray, inc_ptr: np.ndarray, inc: np.ndarray, order: np.ndarray,
    sweeps: int, target: float, rs: bool = False, sj_keep: float = 0.0,
) -> int:
    """Max-min pattern search of the vertices ``order`` (in place); returns the vertices moved.

    ``rs``: the key is the squareness R^s, and no move takes a star's worst scaled Jacobian
    below min(its own, ``sj_keep``)."""
    n = pts.shape[0]
    active = np.zeros(n, dtype=np.bool_)
    inset = np.zeros(n, dtype=np.bool_)
    for v in order:
        active[v] = True
        inset[v] = True
    kmax = 0
    for v in order:
        kmax = max(kmax, inc_ptr[v + 1] - inc_ptr[v])
    ids = np.empty((kmax, 3), dtype=np.int64)
    pair = np.empty(kmax, dtype=np.int64)
    star = np.empty((kmax, STAR_COLS))
    cx = np.empty(4)
    cy = np.empty(4)
    cq = np.empty((4, 2))
    cand = np.empty((2, 2))
    cdir = np.empty(_OPT_DIRS)
    sdir = np.empty(_OPT_DIRS)
    acap0 = np.zeros(n)
    moves = 0
    for s in range(sweeps):
        moved = False
        # the compass turns between sweeps so a ridge between two directions is not missed
        off = 0.3819660112501051 * s * 2.0 * math.pi / _OPT_DIRS
        for d in range(_OPT_DIRS):
            a = off + 2.0 * math.pi * d / _OPT_DIRS
            cdir[d], sdir[d] = math.cos(a), math.sin(a)
        for v in order:
            if not active[v]:
                continue
            active[v] = False
            lo, k = inc_ptr[v], inc_ptr[v + 1] - inc_ptr[v]
            if k == 0 or not gather_star(pts, qf, inc, lo, k, v, star, ids, pair):
                continue
            h2 = 0.0
            for i in range(k):
                h2 += star[i, STAR_AX] ** 2 + star[i, STAR_AY] ** 2
            h = math.sqrt(h2 / k)
            w0, p0, e0, a0, s0, _ = _star_eval(pts, qf, inc, lo, k, v, 0.0, 0.0, target, cx,
                                               cy, cq, rs)
            probe = -1     # the quad that refused the last position
            smin = min(s0, sj_keep) if rs else -np.inf
            emin = min(e0, _OPT_EDGE * h)
            if acap0[v] == 0.0:          # the cap is set by the star as it was first seen
                acap0[v] = max(a0, _OPT_ASPECT)
            acap = acap0[v]
            bx, by, bw, bp = 0.0, 0.0, w0, p0
            # jump candidates first: the Laplacian and the angle-based positions of smoothing
            star_candidates(star, pair, k, cand)
            for i in range(2):
                for frac in (1.0, 0.5):
                    tx, ty = frac * cand[i, 0], frac * cand[i, 1]
                    w, pn, e, a, sw, stop = _star_eval(pts, qf, inc, lo, k, v, tx, ty, target,
                                                       cx, cy, cq, rs, bw, emin, acap, smin,
                                                       probe)
                    probe = stop if stop >= 0 else probe
                    if w >= w0 and e >= emin and a <= acap and sw >= smin and \
                            _opt_better(w, pn, bw, bp):
                        bx, by, bw, bp = tx, ty, w, pn
            step = _OPT_STEP0 * h
            it = 0
            while step > _OPT_STEP_MIN * h and it < _OPT_ITERS:
                it += 1
                gx, gy, gw, gp = bx, by, bw, bp
                for d in range(_OPT_DIRS):
                    tx, ty = bx + step * cdir[d], by + step * sdir[d]
                    w, pn, e, a, sw, stop = _star_eval(pts, qf, inc, lo, k, v, tx, ty, target,
                                                       cx, cy, cq, rs, gw, emin, acap, smin,
                                                       probe)
                    probe = stop if stop >= 0 else probe
                    if w < w0 or e < emin or a > acap or sw < smin:
                        continue
                    if _opt_better(w, pn, gw, gp):
                        gx, gy, gw, gp = tx, ty, w, pn
                if gx != bx or gy != by:
                    bx, by, bw, bp = gx, gy, gw, gp
                else:
                    step *= 0.5
            if (bw > w0 + 1e-6 or bp < p0 * (1.0 - 1e-3)) and bw > 0.0:
                pts[v, 0] += bx
                pts[v, 1] += by
                moves += 1
                moved = True
                for i in range(k):
                    for j in range(3):
                        u = ids[i, j]
                        if inset[u]:
                            active[u] = True
        if not moved:
            break
    return moves
