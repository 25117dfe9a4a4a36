"""The rule policy: classical advancing-front practice, scored by the quad it would make.

For a reference vertex P0 every update type is built with the classical
placement (parallelogram / bisector point for type 1, a near-square on the
edge P0-P1r for type 4, closures with existing vertices for types 2 and 3,
plus the closures onto other parts of the front that a paver uses when two
fronts meet), and scored by the squareness R^s of the new quad (paper eq. 11),
lowered when the step leaves a sharp front angle or finalises an interior
vertex at a valence other than 4. The engine tries them best first.

Proposal rows (``PR``, columns ``protocol.COL_*``): type, score, x1, y1, x2, y2, node q,
chain edges k.
Types 1-4 are the paper's; 5 is type 1 with an existing front vertex as the
new vertex (fronts meet), 6 is type 4 whose two new vertices are an existing
front edge (a bridge), 7 is a front split/merge by a chain of k edges
(Theorem 1 generalised).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..engine.front import grid_query, size_at
from ..engine.protocol import (
    BFLAG,
    COL_K,
    COL_NODE,
    COL_SCORE,
    COL_TYPE,
    COL_X1,
    COL_X2,
    COL_Y1,
    COL_Y2,
    L_COUNT,
    LOOP,
    NEXT,
    NQUAD,
    PAR,
    PREV,
    T_BRIDGE,
    T_CONNECT,
    T_LEFT,
    T_ONE,
    T_RIGHT,
    T_SNAP,
    T_TWO,
    V,
)
from ..geometry import angle_from, corner_angle, quad_rs
from .registry import register

DEG = math.pi / 180.0
FLAT_BOUNDARY = 150.0 * DEG
PARALLELOGRAM_BAND = 20.0 * DEG
"""Type 1 proposes the parallelogram completion P1l + P1r - P0 only where the front angle at
P0 is within this of a right angle: elsewhere it copies a sheared corner into the next row,
and row after row a wedge fills with parallelograms (the bisector points do not)."""


@njit(cache=True)
def _valence_factor(S, v, extra):
    """Penalty for finalising vertex v with ``extra`` more quads (interior vertices only)."""
    VI = S.VI
    if VI[v, BFLAG] == 1:
        return 1.0
    c = VI[v, NQUAD] + extra
    if c == 4:
        return 1.0
    if c == 3 or c == 5:
        return 0.82
    return 0.6


@njit(cache=True)
def _residual_factor(res):
    """Penalty for a front angle left at ``res`` radians (sharp spikes are hard to mesh)."""
    lim = 50.0 * DEG
    if res >= lim:
        return 1.0
    if res <= 0.0:
        return 0.0
    return 0.55 + 0.45 * res / lim


@njit(cache=True)
def score_quad(S, q, nodes, final_extra, ht):
    """Score a proposed quad (4, 2) whose corners are front nodes (or -1 for new vertices).

    ``final_extra[k]`` is 1 when corner k leaves the front with this quad;
    ``ht`` is the target size: new edges far from it lower the score.
    """
    FN, FANG = S.FN, S.FANG
    s = quad_rs(q)
    if s <= 0.0:
        return 0.0
    for k in range(4):
        k1 = (k + 1) % 4
        a = nodes[k]
        b = nodes[k1]
        if a >= 0 and b >= 0 and FN[a, NEXT] == b:
            continue
        ln = math.hypot(q[k1, 0] - q[k, 0], q[k1, 1] - q[k, 1])
        r = ln / ht
        if r > 1.0:
            r = 1.0 / r
        s *= r ** 0.3
    for k in range(4):
        n = nodes[k]
        if n < 0:
            continue
        if final_extra[k] == 1:
            s *= _valence_factor(S, FN[n, V], 1)
            if S.VI[FN[n, V], BFLAG] == 1 and corner_angle(q, k) > FLAT_BOUNDARY:
                # a boundary vertex left with one quad and a flat corner: a sliver quad
                s *= 0.1
        else:
            s *= _residual_factor(FANG[n] - corner_angle(q, k))
    return s


@njit(cache=True)
def _rest_convex(S, a, b, c, d):
    """Whether the four front nodes a, b, c, d (a loop left by a closure) form a valid quad."""
    P, FN = S.P, S.FN
    r = np.empty((4, 2))
    for k, n in enumerate((a, b, c, d)):
        r[k, 0] = P[FN[n, V], 0]
        r[k, 1] = P[FN[n, V], 1]
    return quad_rs(r) > 0.15


@njit(cache=True)
def _steps(S, a, b, maxk):
    """Edges from node a forward to node b when at most maxk, else -1."""
    FN = S.FN
    x = a
    for k in range(maxk + 1):
        if x == b:
            return k
        x = FN[x, NEXT]
    return -1


@njit(cache=True)
def _sub_ok(S, a, b):
    """A split leaves the loop a -> ... -> b -> a: False when it is a bad four-edge loop."""
    FN = S.FN
    d = _steps(S, a, b, 3)
    if d != 3:
        return True
    x1 = FN[a, NEXT]
    return _rest_convex(S, a, x1, FN[x1, NEXT], b)


@njit(cache=True)
def _put(PR, k, t, score, x1, y1, x2, y2, q, chain):
    if k >= PR.shape[0]:
        return k
    PR[k, COL_TYPE] = t
    PR[k, COL_SCORE] = score
    PR[k, COL_X1] = x1
    PR[k, COL_Y1] = y1
    PR[k, COL_X2] = x2
    PR[k, COL_Y2] = y2
    PR[k, COL_NODE] = q
    PR[k, COL_K] = chain
    return k + 1


@njit(cache=True)
def rules_propose(S, n, PR, buf, relax):
    """Fill PR with scored proposals for reference node n, best first; return their number."""
    P, FN, FANG, LP = S.P, S.FN, S.FANG, S.LP
    r1 = FN[n, NEXT]
    r2 = FN[r1, NEXT]
    l1 = FN[n, PREV]
    l2 = FN[l1, PREV]
    count = LP[FN[n, LOOP], L_COUNT]
    v0 = FN[n, V]
    x0, y0 = P[v0, 0], P[v0, 1]
    xr, yr = P[FN[r1, V], 0], P[FN[r1, V], 1]
    xl, yl = P[FN[l1, V], 0], P[FN[l1, V], 1]
    th = FANG[n]
    er = math.hypot(xr - x0, yr - y0)
    el = math.hypot(xl - x0, yl - y0)
    ht = size_at(S, x0, y0)
    lo = S.SGP[6] * ht   # the row bounds (engine.front.ROWS)
    hi = S.SGP[7] * ht
    L = min(max(0.5 * (er + el), lo), hi)
    urx = (xr - x0) / er
    ury = (yr - y0) / er
    q = np.empty((4, 2))
    nodes = np.empty(4, np.int64)
    fin = np.zeros(4, np.int64)
    k = 0

    # type 1: quad (P1l, P0, P1r, X)
    if th < 175.0 * DEG:
        nodes[0] = l1
        nodes[1] = n
        nodes[2] = r1
        nodes[3] = -1
        fin[:] = 0
        fin[1] = 1
        q[0, 0] = xl
        q[0, 1] = yl
        q[1, 0] = x0
        q[1, 1] = y0
        q[2, 0] = xr
        q[2, 1] = yr
        half = 0.5 * th
        bx = math.cos(half) * urx - math.sin(half) * ury
        by = math.sin(half) * urx + math.cos(half) * ury
        for c in range(0 if abs(th - 0.5 * math.pi) < PARALLELOGRAM_BAND else 1, 4):
            if c == 0:
                px = xl + xr - x0
                py = yl + yr - y0
            else:
                if c == 1:
                    d = L * math.sqrt(2.0)
                elif c == 2:
                    d = 0.5 * L * (math.sqrt(2.0) + 2.0 * math.cos(half))
                else:
                    d = 0.8 * L * math.sqrt(2.0)
                px = x0 + d * bx
                py = y0 + d * by
            q[3, 0] = px
            q[3, 1] = py
            s = score_quad(S, q, nodes, fin, ht)
            if s > 0.0:
                k = _put(PR, k, T_ONE, s, px, py, 0.0, 0.0, -1, 0)

    # types 2 and 3: close with existing vertices
    if count >= 6:
        xr2, yr2 = P[FN[r2, V], 0], P[FN[r2, V], 1]
        q[0, 0] = xl
        q[0, 1] = yl
        q[1, 0] = x0
        q[1, 1] = y0
        q[2, 0] = xr
        q[2, 1] = yr
        q[3, 0] = xr2
        q[3, 1] = yr2
        nodes[0] = l1
        nodes[1] = n
        nodes[2] = r1
        nodes[3] = r2
        fin[:] = 0
        fin[1] = 1
        fin[2] = 1
        s = score_quad(S, q, nodes, fin, ht)
        if count == 6 and not _rest_convex(S, l2, l1, r2, FN[r2, NEXT]):
            s *= 0.05
        if s > 0.0:
            k = _put(PR, k, T_RIGHT, s, 0.0, 0.0, 0.0, 0.0, -1, 0)
        xl2, yl2 = P[FN[l2, V], 0], P[FN[l2, V], 1]
        q[0, 0] = xl2
        q[0, 1] = yl2
        q[1, 0] = xl
        q[1, 1] = yl
        q[2, 0] = x0
        q[2, 1] = y0
        q[3, 0] = xr
        q[3, 1] = yr
        nodes[0] = l2
        nodes[1] = l1
        nodes[2] = n
        nodes[3] = r1
        fin[:] = 0
        fin[1] = 1
        fin[2] = 1
        s = score_quad(S, q, nodes, fin, ht)
        if count == 6 and not _rest_convex(S, l2, r1, r2, FN[r2, NEXT]):
            s *= 0.05
        if s > 0.0:
            k = _put(PR, k, T_LEFT, s, 0.0, 0.0, 0.0, 0.0, -1, 0)

    # type 4: quad (P0, P1r, X1, X2) on the edge P0-P1r
    thr = FANG[r1]
    if (th > 100.0 * DEG and thr > 100.0 * DEG) or relax >= 2:
        a0 = min(0.5 * math.pi, 0.5 * th)
        a1 = min(0.5 * math.pi, 0.5 * thr)
        for c in range(2):
            h = min(max(er, lo), hi) * (1.0, 0.85)[c]
            x2 = x0 + h * (math.cos(a0) * urx - math.sin(a0) * ury)
            y2 = y0 + h * (math.sin(a0) * urx + math.cos(a0) * ury)
            # at P1r rotate the direction to P0 clockwise by a1
            ux = -urx
            uy = -ury
            x1 = xr + h * (math.cos(a1) * ux + math.sin(a1) * uy)
            y1 = yr + h * (-math.sin(a1) * ux + math.cos(a1) * uy)
            q[0, 0] = x0
            q[0, 1] = y0
            q[1, 0] = xr
            q[1, 1] = yr
            q[2, 0] = x1
            q[2, 1] = y1
            q[3, 0] = x2
            q[3, 1] = y2
            nodes[0] = n
            nodes[1] = r1
            nodes[2] = -1
            nodes[3] = -1
            fin[:] = 0
            s = score_quad(S, q, nodes, fin, ht)
            if s > 0.0:
                k = _put(PR, k, T_TWO, s, x1, y1, x2, y2, -1, 0)

    # fronts meeting: snaps onto existing front vertices, bridges, splits
    R = 1.9 * L
    m = grid_query(S, x0 - R, y0 - R, x0 + R, y0 + R, buf)
    for i in range(m):
        qn = buf[i]
        if qn == n or qn == l1 or qn == r1:
            continue
        vq = FN[qn, V]
        qx, qy = P[vq, 0], P[vq, 1]
        dq = math.hypot(qx - x0, qy - y0)
        if dq > R or dq == 0.0:
            continue
        a = angle_from(urx, ury, qx - x0, qy - y0)
        if a <= 0.0 or a >= th:
            continue
        same = FN[qn, LOOP] == FN[n, LOOP]
        # type 5: quad (P1l, P0, P1r, Q)
        if qn != l2 and qn != r2 and vq != FN[l1, V] and vq != FN[r1, V] and th < 175.0 * DEG:
            if (not same) or FN[qn, PAR] == FN[n, PAR]:
                q[0, 0] = xl
                q[0, 1] = yl
                q[1, 0] = x0
                q[1, 1] = y0
                q[2, 0] = xr
                q[2, 1] = yr
                q[3, 0] = qx
                q[3, 1] = qy
                nodes[0] = l1
                nodes[1] = n
                nodes[2] = r1
                nodes[3] = qn
                fin[:] = 0
                fin[1] = 1
                s = score_quad(S, q, nodes, fin, ht)
                if same and not (_sub_ok(S, r1, qn) and _sub_ok(S, qn, l1)):
                    s *= 0.05
                if s > 0.0:
                    k = _put(PR, k, T_SNAP, 1.05 * s, qx, qy, 0.0, 0.0, qn, 0)
        # type 6: bridge quad (P0, P1r, Qa, Qb) with Qa = qn, Qb = next(qn)
        qb = FN[qn, NEXT]
        if qb != n and qb != r1 and qn != r2 and FN[qb, V] != v0 and vq != FN[r1, V]:
            if (not same) or FN[qn, PAR] == FN[n, PAR]:
                vb = FN[qb, V]
                q[0, 0] = x0
                q[0, 1] = y0
                q[1, 0] = xr
                q[1, 1] = yr
                q[2, 0] = qx
                q[2, 1] = qy
                q[3, 0] = P[vb, 0]
                q[3, 1] = P[vb, 1]
                nodes[0] = n
                nodes[1] = r1
                nodes[2] = qn
                nodes[3] = qb
                fin[:] = 0
                s = score_quad(S, q, nodes, fin, ht)
                if same and not (_sub_ok(S, r1, qn) and _sub_ok(S, qb, n)):
                    s *= 0.05
                if s > 0.0:
                    k = _put(PR, k, T_BRIDGE, 1.05 * s, qx, qy, P[vb, 0], P[vb, 1], qn, 0)
        # type 7: split / merge by a chain of edges from P0 to Q
        if relax >= 1 and qn != l2 and qn != r2:
            kk = max(1, int(round(dq / L)))
            if same and (kk % 2) != ((FN[qn, PAR] + FN[n, PAR]) % 2):
                kk = kk + 1 if kk == 1 or (dq / L) > kk else kk - 1
            ratio = dq / (kk * L)
            s = 0.5 * min(ratio, 1.0 / ratio)
            k = _put(PR, k, T_CONNECT, s, qx, qy, 0.0, 0.0, qn, kk)

    sort_rows(PR, k)
    return k


@njit(cache=True)
def sort_rows(PR, k):
    """Order the first k proposal rows best first by ``COL_SCORE`` (insertion sort, stable:
    a few dozen rows)."""
    for i in range(1, k):
        j = i
        while j > 0 and PR[j, COL_SCORE] > PR[j - 1, COL_SCORE]:
            for c in range(PR.shape[1]):
                t = PR[j, c]
                PR[j, c] = PR[j - 1, c]
                PR[j - 1, c] = t
            j -= 1


@njit(cache=True, inline="always")
def propose(S, n, PR, buf, relax, W, X):
    """The rules' propose kernel of the engine protocol (no arrays of its own)."""
    return rules_propose(S, n, PR, buf, relax)


register("rules", propose, doc="classical advancing-front rules scored by the quad they make")
