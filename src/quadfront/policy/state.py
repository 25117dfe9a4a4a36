"""The observation of one front vertex (paper §3.2), shared by every learned policy.

Layout (``STATE_DIM`` = 28 floats), all in the frame where P0 = (0, 0) and
P1r = (1, 0) (paper eq. 8: translate, scale by 1/|P0 P1r|, rotate):

* 0-7:   P1r .. P4r (x, y)         four front neighbours on the right
* 8-15:  P1l .. P4l (x, y)         four front neighbours on the left
* 16-21: Pc1 .. Pc3 (x, y)         nearest other front vertices, nearest first,
                                   pulled in to at most ``NEAR_RADIUS`` local
                                   lengths; missing ones sit at that radius on
                                   the bisector of the inner angle
* 22-26: EP status of P2r, P1r, P0, P1l, P2l: V - 4 inside, V - 2 on the input
         boundary (-0.5 when V < 2), V the number of quads at the vertex so far
* 27:    local length (mean of the six edges around P0) / |P0 P1r|

New vertices are encoded in normalised polar coordinates about P0: angle
from P0->P1r as a fraction of the inner angle, radius over the total length
of the six edges around P0 (the paper's normalisation).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..engine.front import grid_query
from ..engine.protocol import ALIVE, BFLAG, NEXT, NQUAD, PREV, V
from ..geometry import angle_from

STATE_SCHEMA = 1
STATE_DIM = 28
NEAR_RADIUS = 3.0


@njit(cache=True)
def _ep_status(S, v):
    VI = S.VI
    c = VI[v, NQUAD]
    if VI[v, BFLAG] == 1:
        return -0.5 if c < 2 else float(c - 2)
    return float(c - 4)


@njit(cache=True)
def six_edge_length(S, n):
    """Total length of the three front edges on each side of node n."""
    P, FN = S.P, S.FN
    tot = 0.0
    a = n
    for _ in range(3):
        b = FN[a, NEXT]
        tot += math.hypot(P[FN[b, V], 0] - P[FN[a, V], 0], P[FN[b, V], 1] - P[FN[a, V], 1])
        a = b
    a = n
    for _ in range(3):
        b = FN[a, PREV]
        tot += math.hypot(P[FN[b, V], 0] - P[FN[a, V], 0], P[FN[b, V], 1] - P[FN[a, V], 1])
        a = b
    return tot


@njit(cache=True)
def state_vector(S, n, out, buf):
    """Fill ``out`` (STATE_DIM,) with the observation of front node n."""
    P, FN, FANG = S.P, S.FN, S.FANG
    v0 = FN[n, V]
    x0, y0 = P[v0, 0], P[v0, 1]
    r1 = FN[n, NEXT]
    xr, yr = P[FN[r1, V], 0], P[FN[r1, V], 1]
    d = math.hypot(xr - x0, yr - y0)
    c = (xr - x0) / d
    s = (yr - y0) / d
    inv = 1.0 / d
    k = 0
    a = n
    for _ in range(4):
        a = FN[a, NEXT]
        dx = P[FN[a, V], 0] - x0
        dy = P[FN[a, V], 1] - y0
        out[k] = (c * dx + s * dy) * inv
        out[k + 1] = (-s * dx + c * dy) * inv
        k += 2
    a = n
    for _ in range(4):
        a = FN[a, PREV]
        dx = P[FN[a, V], 0] - x0
        dy = P[FN[a, V], 1] - y0
        out[k] = (c * dx + s * dy) * inv
        out[k + 1] = (-s * dx + c * dy) * inv
        k += 2
    six = six_edge_length(S, n)
    loc = six / 6.0
    R = NEAR_RADIUS * loc
    # neighbourhood to exclude
    excl = np.empty(9, np.int64)
    excl[0] = v0
    a = n
    for j in range(4):
        a = FN[a, NEXT]
        excl[1 + j] = FN[a, V]
    a = n
    for j in range(4):
        a = FN[a, PREV]
        excl[5 + j] = FN[a, V]
    best_d = np.full(3, 1e300)
    best_x = np.zeros(3)
    best_y = np.zeros(3)
    m = grid_query(S, x0 - R, y0 - R, x0 + R, y0 + R, buf)
    for i in range(m):
        e = buf[i]
        if FN[e, ALIVE] != 1:
            continue
        vq = FN[e, V]
        skip = False
        for j in range(9):
            if excl[j] == vq:
                skip = True
        if skip:
            continue
        dx = P[vq, 0] - x0
        dy = P[vq, 1] - y0
        dd = math.hypot(dx, dy)
        # keep the three nearest distinct vertices
        dup = False
        for j in range(3):
            if best_d[j] == dd and best_x[j] == dx and best_y[j] == dy:
                dup = True
        if dup:
            continue
        for j in range(3):
            if dd < best_d[j]:
                for t in range(2, j, -1):
                    best_d[t] = best_d[t - 1]
                    best_x[t] = best_x[t - 1]
                    best_y[t] = best_y[t - 1]
                best_d[j] = dd
                best_x[j] = dx
                best_y[j] = dy
                break
    half = 0.5 * FANG[n]
    for j in range(3):
        if best_d[j] > R:
            # missing: at radius R on the bisector
            bx = math.cos(half) * R
            by = math.sin(half) * R
            out[k] = bx * inv
            out[k + 1] = by * inv
        else:
            dx = best_x[j]
            dy = best_y[j]
            out[k] = (c * dx + s * dy) * inv
            out[k + 1] = (-s * dx + c * dy) * inv
        k += 2
    out[k] = _ep_status(S, FN[FN[r1, NEXT], V])
    out[k + 1] = _ep_status(S, FN[r1, V])
    out[k + 2] = _ep_status(S, v0)
    l1 = FN[n, PREV]
    out[k + 3] = _ep_status(S, FN[l1, V])
    out[k + 4] = _ep_status(S, FN[FN[l1, PREV], V])
    out[k + 5] = loc * inv


@njit(cache=True)
def encode_vertex(S, n, x, y):
    """Normalised polar coordinates (angle fraction, radius fraction) of point (x, y) about node n."""
    P, FN, FANG = S.P, S.FN, S.FANG
    v0 = FN[n, V]
    x0, y0 = P[v0, 0], P[v0, 1]
    vr = FN[FN[n, NEXT], V]
    a = angle_from(P[vr, 0] - x0, P[vr, 1] - y0, x - x0, y - y0)
    return a / FANG[n], math.hypot(x - x0, y - y0) / six_edge_length(S, n)


@njit(cache=True)
def decode_vertex(S, n, af, rf):
    """Point of normalised polar coordinates (af, rf) about node n (inverse of encode_vertex)."""
    P, FN, FANG = S.P, S.FN, S.FANG
    v0 = FN[n, V]
    x0, y0 = P[v0, 0], P[v0, 1]
    vr = FN[FN[n, NEXT], V]
    base = math.atan2(P[vr, 1] - y0, P[vr, 0] - x0)
    ang = base + af * FANG[n]
    r = rf * six_edge_length(S, n)
    return x0 + r * math.cos(ang), y0 + r * math.sin(ang)
