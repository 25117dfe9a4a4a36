"""Array-based front loops, the candidate heap and the spatial grid of front edges.

The whole front lives in one named tuple of arrays (``protocol.Front``) so numba
kernels can share it. A front *node* is one appearance of a mesh vertex on a loop (a
vertex can appear on several loops, or twice on one after a pinch); the edge
of node ``n`` runs from ``n`` to ``next[n]`` and has the unmeshed region on
its left. Stale heap and grid entries are skipped by stamps, never searched.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..geometry import inner_angle
from ..sizing import spread_sizes
from .protocol import (
    ALIVE,
    BFLAG,
    C_ALIVE_LOOPS,
    C_MARK,
    C_NE,
    C_NH,
    C_NL,
    C_NN,
    C_NP,
    C_NQ,
    C_SIZE,
    C_STATUS,
    L_ALIVE,
    L_COUNT,
    LOOP,
    NEXT,
    NQUAD,
    PAR,
    PREV,
    STAMP,
    STATUS_GRID_FULL,
    STATUS_OK,
    STATUS_OVERFLOW,
    V,
    Front,
)

KEY_SIZE_WEIGHT = 0.5
ROWS = (0.75, 1.33)
"""Bounds of a new row's height over the target size (``new_front(rows=)``): a row copies the
length of the front edges it starts from, within these. Where fronts converge the edges
shorten ring after ring, and with these bounds the rows come out at about 0.75 of the size
(a disc's interior)."""
HOLD_ROWS = (0.9, 1.15)
"""The bounds of ``mesh(hold_size=True)``: rows stay within 10-15 % of the size where fronts
converge and diverge (fewer, larger elements in discs and rings; a few more extraordinary
points and a slightly lower mean scaled Jacobian, docs/benchmarks.md)."""


def new_front(points: np.ndarray, boundary: np.ndarray, loops: list[np.ndarray],
                    cap_points: int, cap_quads: int, cell: float, seed_size: np.ndarray,
                    max_size: float, grading: float = 0.3, size_cells: int = 1500,
                    background=None, rows: tuple[float, float] = ROWS):
    """Build the front state for the loops of one region (ids into ``points``).

    ``seed_size`` is the seed size s(i) at every point (boundary points), from
    which a gradation-limited size field (growth ``grading`` per unit distance,
    capped at ``max_size``) is spread over a background grid of at most ``size_cells``
    cells a side (a small re-meshed patch asks for fewer: one tiny edge must not make it
    pay for a 1500 x 1500 grid). ``background(x, y)`` (vectorised, the same coordinates;
    ``background.h_min`` its smallest value), when given, is the size field the grid starts
    from instead of ``max_size`` everywhere (``sizing.Sizing.background``). ``rows``: the
    bounds of a new row's height over the target size (``ROWS``), kept in ``SGP[6:8]``.
    """
    n0 = len(points)
    nb = sum(len(lp) for lp in loops)
    cap_points = max(cap_points, n0 + 16)
    cap_nodes = nb + 2 * cap_points + 64
    P = np.zeros((cap_points, 2))
    P[:n0] = points
    VI = np.zeros((cap_points, 2), np.int64)
    VI[:n0, BFLAG] = boundary
    FN = np.zeros((cap_nodes, 7), np.int64)
    FANG = np.zeros(cap_nodes)
    cap_loops = len(loops) + cap_points // 2 + 16
    LP = np.zeros((cap_loops, 3), np.int64)
    Q = np.zeros((cap_quads, 4), np.int64)
    cap_heap = 4 * nb + 1024
    HK = np.zeros(cap_heap)
    HV = np.zeros((cap_heap, 2), np.int64)
    lo = points.min(axis=0) - cell
    hi = points.max(axis=0) + cell
    nx = max(1, int(math.ceil((hi[0] - lo[0]) / cell)))
    ny = max(1, int(math.ceil((hi[1] - lo[1]) / cell)))
    while nx * ny > 8_000_000:
        cell *= 1.5
        nx = max(1, int(math.ceil((hi[0] - lo[0]) / cell)))
        ny = max(1, int(math.ceil((hi[1] - lo[1]) / cell)))
    GH = -np.ones(nx * ny, np.int64)
    GE = np.zeros((8 * nb + 1024, 3), np.int64)
    GP = np.array([lo[0], lo[1], 1.0 / cell, cell])
    GI = np.array([nx, ny], np.int64)
    C = np.zeros(C_SIZE, np.int64)
    C[C_NP] = n0
    MARK = np.zeros(cap_nodes, np.int64)
    bpts = np.concatenate(loops)
    smin = float(seed_size[bpts].min())
    if background is not None:
        smin = min(smin, float(background.h_min))
    span = float(max(hi[0] - lo[0], hi[1] - lo[1]))
    scell = max(0.5 * smin, span / float(size_cells))
    snx = int(math.ceil((hi[0] - lo[0]) / scell)) + 1
    sny = int(math.ceil((hi[1] - lo[1]) / scell)) + 1
    if background is None:
        SG = np.full((sny, snx), max_size)
    else:
        X, Y = np.meshgrid(lo[0] + scell * np.arange(snx), lo[1] + scell * np.arange(sny))
        SG = np.minimum(np.asarray(background(X, Y), np.float64), max_size)
    SGP = np.array([lo[0], lo[1], 1.0 / scell, scell, grading, max_size, rows[0], rows[1]])
    spread_sizes(SG, SGP, points[bpts], seed_size[bpts])
    S = Front(P, VI, FN, FANG, LP, Q, HK, HV, GH, GE, GP, GI, C, MARK, SG, SGP)
    k = 0
    for li, lp in enumerate(loops):
        m = len(lp)
        ids = np.arange(k, k + m)
        FN[ids, V] = lp
        FN[ids, PREV] = ids - 1            # np.roll(ids, 1)
        FN[k, PREV] = k + m - 1
        FN[ids, NEXT] = ids + 1            # np.roll(ids, -1)
        FN[k + m - 1, NEXT] = k
        FN[ids, LOOP] = li
        FN[ids, ALIVE] = 1
        FN[ids, PAR] = np.arange(m) % 2
        LP[li] = (m, k, 1)
        k += m
    C[C_NN] = k
    C[C_NL] = len(loops)
    C[C_ALIVE_LOOPS] = len(loops)
    _init_front(S)
    return S


@njit(cache=True)
def _init_front(S):
    C = S.C
    for n in range(C[C_NN]):
        touch_edge(S, n)


@njit(cache=True)
def size_at(S, x, y):
    """Target element size at (x, y) from the background size field."""
    SG, SGP = S.SG, S.SGP
    ny, nx = SG.shape
    cx = int((x - SGP[0]) * SGP[2] + 0.5)
    cy = int((y - SGP[1]) * SGP[2] + 0.5)
    cx = min(max(cx, 0), nx - 1)
    cy = min(max(cy, 0), ny - 1)
    return SG[cy, cx]


# ---------------------------------------------------------------- basic access


@njit(cache=True)
def update_angle(S, n):
    """Recompute the inner angle of node n, bump its stamp and push it to the heap.

    The stamp also validates the grid entries of the node's edge: callers use
    ``touch_edge``, which re-registers the edge too.
    """
    P, FN, FANG = S.P, S.FN, S.FANG
    v = FN[n, V]
    a = FN[FN[n, NEXT], V]
    b = FN[FN[n, PREV], V]
    FANG[n] = inner_angle(P[v, 0], P[v, 1], P[a, 0], P[a, 1], P[b, 0], P[b, 1])
    FN[n, STAMP] += 1
    heap_push(S, heap_key(S, n), n, FN[n, STAMP])


@njit(cache=True)
def heap_key(S, n):
    """Candidate order: ascending inner angle, finer parts of the front first (as the paper's code)."""
    P, FN, FANG = S.P, S.FN, S.FANG
    v = FN[n, V]
    a = FN[FN[n, NEXT], V]
    b = FN[FN[n, PREV], V]
    ll = 0.5 * (math.hypot(P[a, 0] - P[v, 0], P[a, 1] - P[v, 1])
                + math.hypot(P[b, 0] - P[v, 0], P[b, 1] - P[v, 1]))
    return FANG[n] + KEY_SIZE_WEIGHT * min(ll / S.SGP[5], 2.0)


@njit(cache=True)
def edge_len(S, n):
    P, FN = S.P, S.FN
    a = FN[n, V]
    b = FN[FN[n, NEXT], V]
    return math.hypot(P[b, 0] - P[a, 0], P[b, 1] - P[a, 1])


@njit(cache=True)
def new_point(S, x, y):
    P, VI, C = S.P, S.VI, S.C
    k = C[C_NP]
    if k >= P.shape[0]:
        C[C_STATUS] = STATUS_OVERFLOW
        return -1
    P[k, 0] = x
    P[k, 1] = y
    VI[k, BFLAG] = 0
    VI[k, NQUAD] = 0
    C[C_NP] = k + 1
    return k


@njit(cache=True)
def new_node(S, v, loop):
    FN, C = S.FN, S.C
    k = C[C_NN]
    if k >= FN.shape[0]:
        C[C_STATUS] = STATUS_OVERFLOW
        return -1
    FN[k, V] = v
    FN[k, LOOP] = loop
    FN[k, ALIVE] = 1
    FN[k, STAMP] = 0
    C[C_NN] = k + 1
    return k


@njit(cache=True)
def new_loop(S):
    LP, C = S.LP, S.C
    k = C[C_NL]
    if k >= LP.shape[0]:
        C[C_STATUS] = STATUS_OVERFLOW
        return -1
    LP[k, L_COUNT] = 0
    LP[k, L_ALIVE] = 1
    C[C_NL] = k + 1
    C[C_ALIVE_LOOPS] += 1
    return k


@njit(cache=True)
def add_quad(S, a, b, c, d):
    Q, VI, C = S.Q, S.VI, S.C
    k = C[C_NQ]
    if k >= Q.shape[0]:
        C[C_STATUS] = STATUS_OVERFLOW
        return -1
    Q[k, 0] = a
    Q[k, 1] = b
    Q[k, 2] = c
    Q[k, 3] = d
    VI[a, NQUAD] += 1
    VI[b, NQUAD] += 1
    VI[c, NQUAD] += 1
    VI[d, NQUAD] += 1
    C[C_NQ] = k + 1
    return k


@njit(cache=True)
def kill_node(S, n):
    FN = S.FN
    FN[n, ALIVE] = 0
    FN[n, STAMP] += 1


@njit(cache=True)
def kill_loop(S, li):
    LP, C = S.LP, S.C
    if LP[li, L_ALIVE] == 1:
        LP[li, L_ALIVE] = 0
        C[C_ALIVE_LOOPS] -= 1


@njit(cache=True)
def relabel_count(S, start, loop):
    """Walk the loop from node start, set every node's loop id, return the edge count."""
    FN = S.FN
    n = start
    k = 0
    while True:
        FN[n, LOOP] = loop
        k += 1
        n = FN[n, NEXT]
        if n == start or k > FN.shape[0]:
            break
    return k


# ---------------------------------------------------------------- heap (min by key)


@njit(cache=True)
def _heap_put(S, key, node, stamp):
    """Append and sift up; the caller has checked the capacity."""
    HK, HV, C = S.HK, S.HV, S.C
    i = C[C_NH]
    HK[i] = key
    HV[i, 0] = node
    HV[i, 1] = stamp
    C[C_NH] = i + 1
    while i > 0:
        p = (i - 1) // 2
        if HK[p] <= HK[i]:
            break
        HK[p], HK[i] = HK[i], HK[p]
        t0 = HV[p, 0]
        t1 = HV[p, 1]
        HV[p, 0] = HV[i, 0]
        HV[p, 1] = HV[i, 1]
        HV[i, 0] = t0
        HV[i, 1] = t1
        i = p


@njit(cache=True)
def heap_push(S, key, node, stamp):
    HK, C = S.HK, S.C
    if C[C_NH] >= HK.shape[0]:
        heap_compact(S)
        if C[C_NH] >= HK.shape[0]:
            C[C_STATUS] = STATUS_OVERFLOW
            return
    _heap_put(S, key, node, stamp)


@njit(cache=True)
def heap_pop(S):
    """Pop the entry of smallest key; returns (key, node, stamp) or node -1 when empty."""
    HK, HV, C = S.HK, S.HV, S.C
    m = C[C_NH]
    if m == 0:
        return 0.0, -1, -1
    key = HK[0]
    node = HV[0, 0]
    stamp = HV[0, 1]
    m -= 1
    C[C_NH] = m
    if m > 0:
        HK[0] = HK[m]
        HV[0, 0] = HV[m, 0]
        HV[0, 1] = HV[m, 1]
        i = 0
        while True:
            lft = 2 * i + 1
            if lft >= m:
                break
            j = lft
            if lft + 1 < m and HK[lft + 1] < HK[lft]:
                j = lft + 1
            if HK[i] <= HK[j]:
                break
            HK[j], HK[i] = HK[i], HK[j]
            t0 = HV[j, 0]
            t1 = HV[j, 1]
            HV[j, 0] = HV[i, 0]
            HV[j, 1] = HV[i, 1]
            HV[i, 0] = t0
            HV[i, 1] = t1
            i = j
    return key, node, stamp


@njit(cache=True)
def heap_compact(S):
    """Drop stale entries (dead nodes, old stamps) and re-heapify."""
    HK, HV, FN, C = S.HK, S.HV, S.FN, S.C
    m = C[C_NH]
    k = 0
    for i in range(m):
        n = HV[i, 0]
        if FN[n, ALIVE] == 1 and FN[n, STAMP] == HV[i, 1]:
            HK[k] = HK[i]
            HV[k, 0] = n
            HV[k, 1] = HV[i, 1]
            k += 1
    C[C_NH] = 0
    keys = HK[:k].copy()
    vals = HV[:k].copy()
    for i in range(k):
        _heap_put(S, keys[i], vals[i, 0], vals[i, 1])


# ---------------------------------------------------------------- spatial grid of front edges


@njit(cache=True)
def _cell_range(S, x0, y0, x1, y1):
    GP, GI = S.GP, S.GI
    nx, ny = GI[0], GI[1]
    i0 = int((min(x0, x1) - GP[0]) * GP[2])
    i1 = int((max(x0, x1) - GP[0]) * GP[2])
    j0 = int((min(y0, y1) - GP[1]) * GP[2])
    j1 = int((max(y0, y1) - GP[1]) * GP[2])
    i0 = min(max(i0, 0), nx - 1)
    i1 = min(max(i1, 0), nx - 1)
    j0 = min(max(j0, 0), ny - 1)
    j1 = min(max(j1, 0), ny - 1)
    return i0, i1, j0, j1


@njit(cache=True)
def _grid_put(S, n):
    """Register the edge of node n in every cell its bounding box touches; False when full."""
    P, FN, GH, GE, GI, C = S.P, S.FN, S.GH, S.GE, S.GI, S.C
    a = FN[n, V]
    b = FN[FN[n, NEXT], V]
    i0, i1, j0, j1 = _cell_range(S, P[a, 0], P[a, 1], P[b, 0], P[b, 1])
    nx = GI[0]
    if C[C_NE] + (i1 - i0 + 1) * (j1 - j0 + 1) > GE.shape[0]:
        return False
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            e = C[C_NE]
            c = j * nx + i
            GE[e, 0] = GH[c]
            GE[e, 1] = n
            GE[e, 2] = FN[n, STAMP]
            GH[c] = e
            C[C_NE] = e + 1
    return True


@njit(cache=True)
def grid_insert(S, n):
    """Register the edge of node n (n -> next), compacting the entry store when it is full."""
    if not _grid_put(S, n):
        grid_compact(S)
        if not _grid_put(S, n):
            S.C[C_STATUS] = STATUS_GRID_FULL


@njit(cache=True)
def grid_compact(S):
    """Rebuild the grid from the live edges (called when the entry store is full)."""
    FN, GH, C = S.FN, S.GH, S.C
    GH[:] = -1
    C[C_NE] = 0
    for n in range(C[C_NN]):
        if FN[n, ALIVE] == 1:
            if not _grid_put(S, n):
                C[C_STATUS] = STATUS_GRID_FULL
                return


def grow_grid(S: Front) -> Front:
    """The front state with twice the grid's entry store, rebuilt from the live edges.

    An edge is registered in every cell of its bounding box, so where the front coarsens far
    beyond the cell (tiny boundary seeds, a coarse interior) the store sized from the boundary
    fills up: the engine stops with ``STATUS_GRID_FULL`` and ``engine.advance`` grows the store
    and resumes (the step that filled it is complete but for its grid entries, which the
    rebuild adds)."""
    GE = S.GE
    S = S._replace(GE=np.zeros((2 * GE.shape[0], GE.shape[1]), GE.dtype))
    S.C[C_STATUS] = STATUS_OK
    grid_compact(S)
    return S


@njit(cache=True)
def grid_query(S, x0, y0, x1, y1, out):
    """Collect the live front edges (their start nodes) whose cells meet the box; returns count."""
    FN, GH, GE, GI, C, MARK = S.FN, S.GH, S.GE, S.GI, S.C, S.MARK
    C[C_MARK] += 1
    mark = C[C_MARK]
    i0, i1, j0, j1 = _cell_range(S, x0, y0, x1, y1)
    nx = GI[0]
    k = 0
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            e = GH[j * nx + i]
            while e >= 0:
                n = GE[e, 1]
                if FN[n, ALIVE] == 1 and FN[n, STAMP] == GE[e, 2] and MARK[n] != mark:
                    MARK[n] = mark
                    if k < out.shape[0]:
                        out[k] = n
                        k += 1
                e = GE[e, 0]
    return k


@njit(cache=True)
def touch_edge(S, n):
    """The edge of node n changed (its end moved or its next changed): re-register it.

    The stamp is shared with the heap entry of the node, so the angle is
    refreshed at the same time.
    """
    update_angle(S, n)
    grid_insert(S, n)
