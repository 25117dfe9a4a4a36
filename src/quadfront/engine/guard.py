"""The guard: every proposed quad is checked against the front before it is made.

A quad is accepted when it is strictly convex and counter-clockwise (scaled Jacobian of
every corner at least ``SJ_VALID``), each corner on the front lies inside its wedge, no
front vertex lies inside it and no other front edge comes closer than ``NEAR_VERTEX`` /
``NEAR_EDGE`` local lengths (margins that shrink with the relax level, ``NEAR_RELAX``); the
search uses the front's spatial grid. ``guard`` returns the quad's clearance (the selection
prefers quads that leave room), ``guard_chain`` checks the chain of a front split (type 7).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..geometry import angle_from, orient, point_segment_dist2, quad_min_sj, segment_segment_dist2
from .front import grid_query
from .protocol import COL_NODE, COL_TYPE, COL_X1, COL_X2, COL_Y1, COL_Y2, NEXT, PREV, T_BRIDGE, T_LEFT, T_ONE, T_RIGHT, T_SNAP, V

SJ_VALID = 1e-3      # validity floor of the guard (scaled Jacobian of every corner)
WEDGE_EPS = 1e-7     # angular margin of the wedge test (radians)
NEAR_VERTEX = 0.30   # new vertex at least this many local lengths from other front edges
NEAR_EDGE = 0.08     # new edges at least this many local lengths from other front edges
NEAR_RELAX = (1.0, 0.6, 0.15)   # the closeness margins shrink as the thresholds relax


@njit(cache=True)
def _wedge_ok(S, node, qxn, qyn, qxp, qyp, same_next, same_prev):
    """The quad corner at front node ``node`` (towards quad-next and quad-prev) lies in its wedge."""
    P, FN, FANG = S.P, S.FN, S.FANG
    v = FN[node, V]
    x, y = P[v, 0], P[v, 1]
    vn = FN[FN[node, NEXT], V]
    ux, uy = P[vn, 0] - x, P[vn, 1] - y
    th = FANG[node]
    a0 = 0.0 if same_next else angle_from(ux, uy, qxn - x, qyn - y)
    a1 = th if same_prev else angle_from(ux, uy, qxp - x, qyp - y)
    if not same_next and (a0 < WEDGE_EPS or a0 > th - WEDGE_EPS):
        return False
    if not same_prev and (a1 < WEDGE_EPS or a1 > th - WEDGE_EPS):
        return False
    return a0 < a1


@njit(cache=True)
def guard(S, q, nodes, L, buf, relax=0):
    """Clearance of the quad q (4, 2) with corners at front nodes (or -1 = new vertex); -1 if invalid.

    The clearance is the distance from the new vertices to the nearest front
    edge not touching the quad, in local lengths (capped at 1; 1 when the quad
    has no new vertex): the selection prefers quads that leave room.
    """
    P, FN = S.P, S.FN
    if quad_min_sj(q) < SJ_VALID:
        return -1.0
    vid = np.empty(4, np.int64)
    for k in range(4):
        vid[k] = FN[nodes[k], V] if nodes[k] >= 0 else -1
    front_edge = np.zeros(4, np.bool_)
    for k in range(4):
        a = nodes[k]
        b = nodes[(k + 1) % 4]
        if a >= 0 and b >= 0 and FN[a, NEXT] == b:
            front_edge[k] = True
    # wedges at existing corners
    for k in range(4):
        n = nodes[k]
        if n < 0:
            continue
        kn = (k + 1) % 4
        kp = (k + 3) % 4
        if not _wedge_ok(S, n, q[kn, 0], q[kn, 1], q[kp, 0], q[kp, 1],
                         front_edge[k], front_edge[kp] and FN[n, PREV] == nodes[kp]):
            return -1.0
    # local search
    xmin = min(q[0, 0], q[1, 0], q[2, 0], q[3, 0]) - NEAR_VERTEX * L
    xmax = max(q[0, 0], q[1, 0], q[2, 0], q[3, 0]) + NEAR_VERTEX * L
    ymin = min(q[0, 1], q[1, 1], q[2, 1], q[3, 1]) - NEAR_VERTEX * L
    ymax = max(q[0, 1], q[1, 1], q[2, 1], q[3, 1]) + NEAR_VERTEX * L
    m = grid_query(S, xmin, ymin, xmax, ymax, buf)
    if m >= buf.shape[0]:
        return -1.0
    tv2 = (NEAR_VERTEX * NEAR_RELAX[relax] * L) ** 2
    te2 = (NEAR_EDGE * NEAR_RELAX[relax] * L) ** 2
    tiny2 = (1e-6 * L) ** 2
    clear2 = L * L
    for i in range(m):
        e = buf[i]
        e2 = FN[e, NEXT]
        va = FN[e, V]
        vb = FN[e2, V]
        skip = False
        for k in range(4):
            if front_edge[k] and nodes[k] == e:
                skip = True
        if skip:
            continue
        ax, ay = P[va, 0], P[va, 1]
        bx, by = P[vb, 0], P[vb, 1]
        # front vertex inside the quad (or on its boundary)
        inq = True
        for k in range(4):
            if va == vid[k]:
                inq = False
                break
        if inq:
            for k in range(4):
                k1 = (k + 1) % 4
                if orient(q[k, 0], q[k, 1], q[k1, 0], q[k1, 1], ax, ay) < -1e-12 * L * L:
                    inq = False
                    break
            if inq:
                return -1.0
        incident = False
        for k in range(4):
            if vid[k] >= 0 and (va == vid[k] or vb == vid[k]):
                incident = True
        for k in range(4):
            k1 = (k + 1) % 4
            if front_edge[k]:
                continue
            ia = vid[k]
            ib = vid[k1]
            shares = (ia >= 0 and (ia == va or ia == vb)) or (ib >= 0 and (ib == va or ib == vb))
            if shares:
                continue
            d2 = segment_segment_dist2(q[k, 0], q[k, 1], q[k1, 0], q[k1, 1], ax, ay, bx, by)
            lim = tiny2 if incident else te2
            if d2 <= lim:
                return -1.0
        for k in range(4):
            if vid[k] >= 0:
                continue
            d2 = point_segment_dist2(q[k, 0], q[k, 1], ax, ay, bx, by)
            lim = tiny2 if incident else tv2
            if d2 <= lim:
                return -1.0
            if not incident and d2 < clear2:
                clear2 = d2
    return min(1.0, math.sqrt(clear2) / L)


@njit(cache=True)
def guard_chain(S, n, qn, L, buf):
    """True when the straight chain from front node n to front node qn may split the front."""
    P, FN = S.P, S.FN
    v0 = FN[n, V]
    vq = FN[qn, V]
    if v0 == vq:
        return False
    x0, y0 = P[v0, 0], P[v0, 1]
    x1, y1 = P[vq, 0], P[vq, 1]
    # direction inside both wedges
    for node, ox, oy, tx, ty in ((n, x0, y0, x1, y1), (qn, x1, y1, x0, y0)):
        vn = FN[FN[node, NEXT], V]
        a = angle_from(P[vn, 0] - ox, P[vn, 1] - oy, tx - ox, ty - oy)
        if a < 1e-3 or a > S.FANG[node] - 1e-3:
            return False
    m = grid_query(S, min(x0, x1) - L, min(y0, y1) - L, max(x0, x1) + L, max(y0, y1) + L, buf)
    if m >= buf.shape[0]:
        return False
    lim = (0.25 * L) ** 2
    for i in range(m):
        e = buf[i]
        va = FN[e, V]
        vb = FN[FN[e, NEXT], V]
        if va == v0 or vb == v0 or va == vq or vb == vq:
            continue
        if segment_segment_dist2(x0, y0, x1, y1, P[va, 0], P[va, 1], P[vb, 0], P[vb, 1]) <= lim:
            return False
    return True



@njit(cache=True)
def proposal_quad(S, n, PR, i, q, nodes):
    """Corners of proposal row i as a (4, 2) quad and their front nodes (-1 for new vertices)."""
    P, FN = S.P, S.FN
    t = int(PR[i, COL_TYPE])
    r1 = FN[n, NEXT]
    l1 = FN[n, PREV]
    if t == T_ONE or t == T_SNAP:
        nodes[0] = l1
        nodes[1] = n
        nodes[2] = r1
        nodes[3] = int(PR[i, COL_NODE]) if t == T_SNAP else -1
        q[3, 0] = PR[i, COL_X1]
        q[3, 1] = PR[i, COL_Y1]
    elif t == T_RIGHT:
        nodes[0] = l1
        nodes[1] = n
        nodes[2] = r1
        nodes[3] = FN[r1, NEXT]
    elif t == T_LEFT:
        nodes[0] = FN[l1, PREV]
        nodes[1] = l1
        nodes[2] = n
        nodes[3] = r1
    else:  # T_TWO, T_BRIDGE
        nodes[0] = n
        nodes[1] = r1
        if t == T_BRIDGE:
            nodes[2] = int(PR[i, COL_NODE])
            nodes[3] = FN[nodes[2], NEXT]
        else:
            nodes[2] = -1
            nodes[3] = -1
        q[2, 0] = PR[i, COL_X1]
        q[2, 1] = PR[i, COL_Y1]
        q[3, 0] = PR[i, COL_X2]
        q[3, 1] = PR[i, COL_Y2]
    for k in range(4):
        if nodes[k] >= 0:
            v = FN[nodes[k], V]
            q[k, 0] = P[v, 0]
            q[k, 1] = P[v, 1]


@njit(cache=True)
def clearance_factor(c):
    """Score factor for a quad whose new vertices lie c local lengths from other front parts."""
    if c >= 0.9:
        return 1.0
    return (c / 0.9) ** 0.7

