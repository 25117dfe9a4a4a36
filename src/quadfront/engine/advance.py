"""The advancing loop (paper Algorithm 1): reference vertex, update type, guard, front update.

A policy only proposes; the guard here checks every proposed quad (strictly
convex, counter-clockwise, inside the front's wedges, not crossing or nearly
touching the front, no front vertex inside) with the local spatial grid.
A rejected proposal falls back to the next-best one, a rejected reference
vertex goes to the back of the heap, and when every vertex has been
rejected the thresholds relax (rules, then front splits); a loop that still
cannot advance is closed by the guaranteed construction in ``fallback.py``.
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .. import front as F
from ..front import (
    ALIVE,
    C_ALIVE_LOOPS,
    C_NN,
    C_NQ,
    C_STATUS,
    L_ALIVE,
    L_COUNT,
    L_HEAD,
    LOOP,
    NEXT,
    PAR,
    PREV,
    STAMP,
    STATUS_OK,
    V,
    add_quad,
    grid_query,
    heap_pop,
    heap_push,
    kill_loop,
    kill_node,
    new_loop,
    new_node,
    new_point,
    touch_edge,
)
from ..geometry import angle_from, orient, point_segment_dist2, quad_min_sj, segment_segment_dist2
from ..policy.rules import (
    PR_COLS,
    PR_ROWS,
    T_BRIDGE,
    T_CONNECT,
    T_LEFT,
    T_ONE,
    T_RIGHT,
    T_SNAP,
    T_TWO,
    rules_propose,
)
from ..policy.sl import dummy_weights, net_propose
from ..state import STATE_DIM, encode_vertex

# counters in C (front.C_SIZE = 64 slots; 0-8 are the front's own)
C_STEPS = 9
C_FB_NEXT = 10      # best proposal rejected by the guard, a lower-ranked one used
C_FB_REJECT = 11    # reference vertex rejected (nothing valid and good enough)
C_FB_RELAX1 = 12    # step taken with relaxed quality threshold
C_FB_RELAX2 = 13    # step taken accepting any valid quad
C_FB_SPLIT = 14     # front split / merge by a chain (Theorem 1)
C_FB_RULES = 15     # learned policy: the step came from the rules, not the networks
C_TYPES = 20        # C[C_TYPES + t] counts update type t (1..7); C_TYPES + 8 closures
C_RESULT = 40
C_REC = 41          # rows written to the decision recorder (``run``'s R)
RESULT_DONE, RESULT_STUCK, RESULT_STEPS, RESULT_OVERFLOW = 0, 1, 2, 3

SJ_VALID = 1e-3      # validity floor of the guard (scaled Jacobian of every corner)
WEDGE_EPS = 1e-7     # angular margin of the wedge test (radians)
NEAR_VERTEX = 0.30   # new vertex at least this many local lengths from other front edges
NEAR_EDGE = 0.08     # new edges at least this many local lengths from other front edges
THRESH = (0.30, 0.10, 1e-12)
NEAR_RELAX = (1.0, 0.6, 0.15)   # the closeness margins shrink as the thresholds relax
REJECT_KEY = 20.0


@njit(cache=True)
def _wedge_ok(S, node, qxn, qyn, qxp, qyp, same_next, same_prev):
    """The quad corner at front node ``node`` (towards quad-next and quad-prev) lies in its wedge."""
    P, FN, FANG = S[0], S[2], S[3]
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
    P, FN = S[0], S[2]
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
    P, FN = S[0], S[2]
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
        if a < 1e-3 or a > S[3][node] - 1e-3:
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


# ---------------------------------------------------------------- loop bookkeeping


@njit(cache=True)
def _split_fix(S, a, b, loop, total):
    """Nodes a and b now lie on two cycles that were loop ``loop``: give the smaller a new id."""
    FN, LP = S[2], S[4]
    x = a
    y = b
    ka = 0
    kb = 0
    while True:
        x = FN[x, NEXT]
        ka += 1
        if x == a:
            small, cnt = a, ka
            break
        y = FN[y, NEXT]
        kb += 1
        if y == b:
            small, cnt = b, kb
            break
    nl = new_loop(S)
    if nl < 0:
        return
    F.relabel_count(S, small, nl)
    LP[nl, L_COUNT] = cnt
    LP[nl, L_HEAD] = small
    LP[loop, L_COUNT] = total - cnt
    LP[loop, L_HEAD] = b if small == a else a
    _check_small(S, nl)
    _check_small(S, loop)


@njit(cache=True)
def _merge_fix(S, entry, keep, other, total):
    """Relabel the nodes of ``other`` (a path starting at ``entry``) into ``keep``, re-alternating parity."""
    FN, LP = S[2], S[4]
    x = entry
    prev_par = FN[FN[x, PREV], PAR]
    guard_steps = 0
    while FN[x, LOOP] != keep and guard_steps < FN.shape[0]:
        FN[x, LOOP] = keep
        FN[x, PAR] = 1 - prev_par
        prev_par = FN[x, PAR]
        x = FN[x, NEXT]
        guard_steps += 1
    kill_loop(S, other)
    LP[other, L_COUNT] = 0
    LP[keep, L_COUNT] = total
    LP[keep, L_HEAD] = entry
    _check_small(S, keep)


@njit(cache=True)
def _check_small(S, loop):
    """A loop of two edges encloses nothing: drop it."""
    FN, LP = S[2], S[4]
    if LP[loop, L_ALIVE] == 1 and LP[loop, L_COUNT] <= 2:
        h = LP[loop, L_HEAD]
        if LP[loop, L_COUNT] == 2:
            kill_node(S, FN[h, NEXT])
        kill_node(S, h)
        kill_loop(S, loop)


@njit(cache=True)
def try_close(S, loop, buf):
    """Close a loop of four edges by its quad when the guard accepts it."""
    P, FN, LP = S[0], S[2], S[4]
    if LP[loop, L_ALIVE] != 1 or LP[loop, L_COUNT] != 4:
        return False
    a = LP[loop, L_HEAD]
    if FN[a, ALIVE] != 1:
        return False
    nodes = np.empty(4, np.int64)
    q = np.empty((4, 2))
    x = a
    for k in range(4):
        nodes[k] = x
        q[k, 0] = P[FN[x, V], 0]
        q[k, 1] = P[FN[x, V], 1]
        x = FN[x, NEXT]
    for i in range(4):
        for j in range(i + 1, 4):
            if FN[nodes[i], V] == FN[nodes[j], V]:
                return False
    L = 0.25 * (math.hypot(q[1, 0] - q[0, 0], q[1, 1] - q[0, 1])
                + math.hypot(q[2, 0] - q[1, 0], q[2, 1] - q[1, 1])
                + math.hypot(q[3, 0] - q[2, 0], q[3, 1] - q[2, 1])
                + math.hypot(q[0, 0] - q[3, 0], q[0, 1] - q[3, 1]))
    if guard(S, q, nodes, L, buf) < 0.0:
        return False
    add_quad(S, FN[nodes[0], V], FN[nodes[1], V], FN[nodes[2], V], FN[nodes[3], V])
    for k in range(4):
        kill_node(S, nodes[k])
    kill_loop(S, loop)
    S[12][C_TYPES + 8] += 1
    return True


# ---------------------------------------------------------------- applying update types


@njit(cache=True)
def apply(S, n, PR, i):
    """Apply proposal row i for reference node n (already accepted by the guard)."""
    t = int(PR[i, 0])
    x1 = -1
    x2 = -1
    if t == T_ONE:
        x1 = new_point(S, PR[i, 2], PR[i, 3])
        if x1 < 0:
            return
    elif t == T_TWO:
        x1 = new_point(S, PR[i, 2], PR[i, 3])
        x2 = new_point(S, PR[i, 4], PR[i, 5])
        if x2 < 0:
            return
    apply_update(S, n, t, x1, x2, int(PR[i, 6]), int(PR[i, 7]))


@njit(cache=True)
def apply_update(S, n, t, x1, x2, qn, k):
    """Update the front at reference node n by type t.

    ``x1``/``x2`` are the vertex ids of the new vertices (type 1: x1; type 4:
    x1 above P1r, x2 above P0), ``qn`` the front node used by types 5-7 and
    ``k`` the chain length of type 7. The replay of teacher meshes calls this
    with the teacher's own vertex ids.
    """
    P, FN, LP, C = S[0], S[2], S[4], S[12]
    r1 = FN[n, NEXT]
    l1 = FN[n, PREV]
    loop = FN[n, LOOP]
    v0 = FN[n, V]
    vr = FN[r1, V]
    vl = FN[l1, V]
    C[C_TYPES + t] += 1
    if t == T_ONE:
        x = x1
        add_quad(S, vl, v0, vr, x)
        FN[n, V] = x
        touch_edge(S, l1)
        touch_edge(S, n)
        touch_edge(S, r1)
        LP[loop, L_HEAD] = n
    elif t == T_RIGHT:
        r2 = FN[r1, NEXT]
        add_quad(S, vl, v0, vr, FN[r2, V])
        kill_node(S, n)
        kill_node(S, r1)
        FN[l1, NEXT] = r2
        FN[r2, PREV] = l1
        LP[loop, L_COUNT] -= 2
        LP[loop, L_HEAD] = l1
        touch_edge(S, l1)
        touch_edge(S, r2)
        _check_small(S, loop)
    elif t == T_LEFT:
        l2 = FN[l1, PREV]
        add_quad(S, FN[l2, V], vl, v0, vr)
        kill_node(S, l1)
        kill_node(S, n)
        FN[l2, NEXT] = r1
        FN[r1, PREV] = l2
        LP[loop, L_COUNT] -= 2
        LP[loop, L_HEAD] = l2
        touch_edge(S, l2)
        touch_edge(S, r1)
        _check_small(S, loop)
    elif t == T_TWO:
        add_quad(S, v0, vr, x1, x2)
        a = new_node(S, x2, loop)
        b = new_node(S, x1, loop)
        if b < 0:
            return
        FN[a, PAR] = 1 - FN[n, PAR]
        FN[b, PAR] = FN[n, PAR]
        FN[n, NEXT] = a
        FN[a, PREV] = n
        FN[a, NEXT] = b
        FN[b, PREV] = a
        FN[b, NEXT] = r1
        FN[r1, PREV] = b
        LP[loop, L_COUNT] += 2
        touch_edge(S, n)
        touch_edge(S, a)
        touch_edge(S, b)
        touch_edge(S, r1)
    elif t == T_SNAP:
        qloop = FN[qn, LOOP]
        add_quad(S, vl, v0, vr, FN[qn, V])
        q1 = new_node(S, FN[qn, V], qloop)
        if q1 < 0:
            return
        old_next = FN[qn, NEXT]
        FN[q1, PAR] = FN[qn, PAR]
        kill_node(S, n)
        FN[l1, NEXT] = q1
        FN[q1, PREV] = l1
        FN[q1, NEXT] = old_next
        FN[old_next, PREV] = q1
        FN[qn, NEXT] = r1
        FN[r1, PREV] = qn
        touch_edge(S, l1)
        touch_edge(S, q1)
        touch_edge(S, qn)
        touch_edge(S, r1)
        if qloop == loop:
            _split_fix(S, q1, qn, loop, LP[loop, L_COUNT])
        else:
            _merge_fix(S, q1, loop, qloop, LP[loop, L_COUNT] + LP[qloop, L_COUNT])
    elif t == T_BRIDGE:
        qa = qn
        qb = FN[qa, NEXT]
        qloop = FN[qa, LOOP]
        add_quad(S, v0, vr, FN[qa, V], FN[qb, V])
        FN[n, NEXT] = qb
        FN[qb, PREV] = n
        FN[qa, NEXT] = r1
        FN[r1, PREV] = qa
        touch_edge(S, n)
        touch_edge(S, qa)
        touch_edge(S, qb)
        touch_edge(S, r1)
        if qloop == loop:
            _split_fix(S, n, r1, loop, LP[loop, L_COUNT])
        else:
            _merge_fix(S, qb, loop, qloop, LP[loop, L_COUNT] + LP[qloop, L_COUNT])
    elif t == T_CONNECT:
        qloop = FN[qn, LOOP]
        vq = FN[qn, V]
        x0, y0 = P[v0, 0], P[v0, 1]
        xq, yq = P[vq, 0], P[vq, 1]
        C[C_FB_SPLIT] += 1
        verts = np.empty(k + 1, np.int64)
        verts[0] = v0
        verts[k] = vq
        for j in range(1, k):
            f = j / k
            verts[j] = new_point(S, x0 + f * (xq - x0), y0 + f * (yq - y0))
            if verts[j] < 0:
                return
        old_qnext = FN[qn, NEXT]
        # cycle A: l1 -> n -> c1 .. c_{k-1} -> qA -> old_qnext
        prevn = n
        for j in range(1, k):
            c = new_node(S, verts[j], qloop)
            if c < 0:
                return
            FN[prevn, NEXT] = c
            FN[c, PREV] = prevn
            FN[c, PAR] = 1 - FN[prevn, PAR]
            prevn = c
        qa_node = new_node(S, vq, qloop)
        if qa_node < 0:
            return
        FN[prevn, NEXT] = qa_node
        FN[qa_node, PREV] = prevn
        FN[qa_node, PAR] = FN[qn, PAR]
        FN[qa_node, NEXT] = old_qnext
        FN[old_qnext, PREV] = qa_node
        # cycle B: qn -> c'_{k-1} .. c'_1 -> nB -> r1
        prevn = qn
        for j in range(k - 1, 0, -1):
            c = new_node(S, verts[j], qloop)
            if c < 0:
                return
            FN[prevn, NEXT] = c
            FN[c, PREV] = prevn
            FN[c, PAR] = 1 - FN[prevn, PAR]
            prevn = c
        nb = new_node(S, v0, qloop)
        if nb < 0:
            return
        FN[prevn, NEXT] = nb
        FN[nb, PREV] = prevn
        FN[nb, PAR] = FN[n, PAR]
        FN[nb, NEXT] = r1
        FN[r1, PREV] = nb
        # refresh every touched node
        x = n
        while True:
            touch_edge(S, x)
            if x == old_qnext:
                break
            x = FN[x, NEXT]
        x = FN[qn, PREV]
        while True:
            touch_edge(S, x)
            if x == r1:
                break
            x = FN[x, NEXT]
        if qloop == loop:
            for j in range(C[C_NN] - (2 * k), C[C_NN]):
                FN[j, LOOP] = loop
            _split_fix(S, n, qn, loop, LP[loop, L_COUNT] + 2 * k)
        else:
            _merge_fix(S, FN[n, NEXT], loop, qloop,
                       LP[loop, L_COUNT] + LP[qloop, L_COUNT] + 2 * k)


@njit(cache=True)
def _proposal_quad(S, n, PR, i, q, nodes):
    """Corners of proposal row i as a (4, 2) quad and their front nodes (-1 for new vertices)."""
    P, FN = S[0], S[2]
    t = int(PR[i, 0])
    r1 = FN[n, NEXT]
    l1 = FN[n, PREV]
    if t == T_ONE or t == T_SNAP:
        nodes[0] = l1
        nodes[1] = n
        nodes[2] = r1
        nodes[3] = int(PR[i, 6]) if t == T_SNAP else -1
        q[3, 0] = PR[i, 2]
        q[3, 1] = PR[i, 3]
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
            nodes[2] = int(PR[i, 6])
            nodes[3] = FN[nodes[2], NEXT]
        else:
            nodes[2] = -1
            nodes[3] = -1
        q[2, 0] = PR[i, 2]
        q[2, 1] = PR[i, 3]
        q[3, 0] = PR[i, 4]
        q[3, 1] = PR[i, 5]
    for k in range(4):
        if nodes[k] >= 0:
            v = FN[nodes[k], V]
            q[k, 0] = P[v, 0]
            q[k, 1] = P[v, 1]


@njit(cache=True)
def _clearance_factor(c):
    """Score factor for a quad whose new vertices lie c local lengths from other front parts."""
    if c >= 0.9:
        return 1.0
    return (c / 0.9) ** 0.7


@njit(cache=True)
def _record(S, R, C, n, kind, label, PR, i, x):
    """One decision row into R (see ``run``); a full recorder drops the row."""
    k = C[C_REC]
    if k >= R.shape[0]:
        return
    R[k, 0] = kind
    R[k, 1] = label
    R[k, 2:6] = 0.0
    if kind == 1:
        t = int(PR[i, 0])
        if t == T_ONE or t == T_TWO:
            R[k, 2], R[k, 3] = encode_vertex(S, n, PR[i, 2], PR[i, 3])
        if t == T_TWO:
            R[k, 4], R[k, 5] = encode_vertex(S, n, PR[i, 4], PR[i, 5])
    v = S[2][n, V]
    R[k, 6] = S[0][v, 0]
    R[k, 7] = S[0][v, 1]
    R[k, 8:] = x[:R.shape[1] - 8]
    C[C_REC] = k + 1


GRID_GROWTHS = 6
"""Times ``advance`` may double the front grid's entry store (``front.grow_grid``) and resume:
64x the store sized from the boundary, a few hundred MB at most on the densest inputs. The
step bound counts across the resumed runs; each run has its own candidate budget, so the
candidates examined stay bounded by (GRID_GROWTHS + 1) x ``max_pops``."""


def _make_run(learned: bool):
    """``run`` for one kind of policy (below); ``learned`` is a constant of the compiled
    function, so numba prunes the other kind's branches before typing them: the rules policy
    never compiles the networks (a first run after installing compiles only what it uses).
    Both variants share one cache index, keyed by the constant."""

    @njit(cache=True)
    def run(S, max_steps, max_pops, W, R):
        """Advance the front until every loop is closed, it is stuck, or a bound is hit.

        ``max_steps`` bounds the front updates, ``max_pops`` the candidates examined; either
        ends the run with the loops left for the fallbacks (meshing always terminates).
        ``learned`` (the factory's constant) False is the rule policy, True the learned one
        with weights ``W`` (policy/sl.py; eight flat arrays, see policy/net.py).

        ``R`` (rows, 8 + STATE_DIM) records the learned policy's decisions when it has rows
        (``record_decisions``): per row kind (0 pi_a, 1 pi_b), label (accept, or type - 1),
        the new vertices in ``encode_vertex`` coordinates (types 1 and 4), the reference
        vertex P0 (the engine's coordinates), then the state.
        """
        FN, LP, C = S[2], S[4], S[12]
        PR = np.zeros((PR_ROWS, PR_COLS))
        buf = np.empty(4096, np.int64)
        q = np.empty((4, 2))
        nodes = np.empty(4, np.int64)
        width = 8 + max(W[1][:, 1].max(), W[3][:, 1].max(), W[5][:, 1].max(), W[7][:, 1].max(),
                        W[1][:, 2].max(), W[3][:, 2].max(), W[5][:, 2].max(), W[7][:, 2].max())
        xs = np.zeros(width)
        hs = np.zeros(width)
        us = np.zeros(width)
        outs = np.zeros(8)
        pops = 0
        while True:
            if C[C_STATUS] != STATUS_OK:
                C[C_RESULT] = RESULT_OVERFLOW
                return
            if C[C_ALIVE_LOOPS] == 0:
                C[C_RESULT] = RESULT_DONE
                return
            if C[C_STEPS] >= max_steps or pops >= max_pops:
                C[C_RESULT] = RESULT_STEPS
                return
            pops += 1
            key, n, stamp = heap_pop(S)
            if n < 0:
                C[C_RESULT] = RESULT_STUCK
                return
            if FN[n, ALIVE] != 1 or FN[n, STAMP] != stamp:
                continue
            # a vertex rejected at relax level r waits in the heap with key >= (r + 1) * REJECT_KEY
            relax = int(key // REJECT_KEY)
            if relax > 2:
                C[C_RESULT] = RESULT_STUCK
                return
            loop = FN[n, LOOP]
            if LP[loop, L_COUNT] <= 4:
                LP[loop, L_HEAD] = n
                if try_close(S, loop, buf):
                    C[C_STEPS] += 1
                    continue
            if learned:
                cnt = net_propose(S, n, PR, buf, relax, W, xs, hs, us, outs)
                if relax == 0:
                    _record(S, R, C, n, 0, outs[7], PR, -1, xs)
            else:
                cnt = rules_propose(S, n, PR, buf, relax)
            L = 0.5 * (F.edge_len(S, n) + F.edge_len(S, FN[n, PREV]))
            best = -1
            best_score = 0.0
            for i in range(cnt):
                raw = PR[i, 1]
                if raw < THRESH[relax] or raw <= best_score:
                    break
                t = int(PR[i, 0])
                if t == T_CONNECT:
                    adj = raw if guard_chain(S, n, int(PR[i, 6]), L, buf) else -1.0
                else:
                    _proposal_quad(S, n, PR, i, q, nodes)
                    c = guard(S, q, nodes, L, buf, relax)
                    adj = -1.0 if c < 0.0 else raw * _clearance_factor(c)
                if adj >= THRESH[relax] and adj > best_score:
                    best = i
                    best_score = adj
            done = False
            if best >= 0:
                if best > 0:
                    C[C_FB_NEXT] += 1
                if relax == 1:
                    C[C_FB_RELAX1] += 1
                elif relax == 2:
                    C[C_FB_RELAX2] += 1
                if learned:
                    if PR[best, 8] == 0.0:
                        C[C_FB_RULES] += 1
                    else:
                        _record(S, R, C, n, 1, PR[best, 0] - 1.0, PR, best, xs)
                apply(S, n, PR, best)
                done = True
            if done:
                C[C_STEPS] += 1
            else:
                C[C_FB_REJECT] += 1
                heap_push(S, (relax + 1) * REJECT_KEY + F.heap_key(S, n), n, stamp)

    return run


run_rules = _make_run(False)
run_learned = _make_run(True)


# ---------------------------------------------------------------- Python side


@dataclass
class EngineResult:
    """Output of the advancing front on one region."""

    points: np.ndarray
    quads: np.ndarray
    steps: int
    fallbacks: dict = field(default_factory=dict)
    type_counts: dict = field(default_factory=dict)
    remaining: list = field(default_factory=list)   # loops (vertex id arrays) left for the fallback


_RECORDS: list | None = None


@contextmanager
def record_decisions():
    """Within the block, every run of a learned policy appends its decisions to the list
    yielded: one array (rows, 8 + STATE_DIM) per region, in ``run``'s recorder layout."""
    global _RECORDS
    prev, _RECORDS = _RECORDS, []
    try:
        yield _RECORDS
    finally:
        _RECORDS = prev


def advance(points: np.ndarray, loops: list[np.ndarray], boundary: np.ndarray,
            *, expected_quads: int, cell: float, seed_size: np.ndarray,
            max_size: float, weights: tuple | None = None,
            size_cells: int = 1500) -> EngineResult:
    """Mesh one region whose front loops (ids into ``points``) have even edge counts.

    ``points`` are in normalised coordinates (domain about 1 across). ``weights``
    (the eight arrays of a learned policy) selects the learned policy; None the rules.
    ``size_cells`` bounds the size-field grid (cells a side).
    """
    used = np.unique(np.concatenate(loops))
    n_in = len(points)
    lmap = -np.ones(n_in, np.int64)
    lmap[used] = np.arange(len(used))
    lpts = points[used]
    lloops = [lmap[lp] for lp in loops]
    nb = len(lpts)
    # The step bound (DESIGN: meshing always terminates) and capacities that cannot be
    # exceeded before it: every step adds at most one quad and, on average, about one vertex.
    max_steps = int(2.5 * expected_quads) + 2 * nb + 1000
    S = F.new_front_state(lpts, boundary[used], lloops, nb + 2 * max_steps + 64,
                          max_steps + nb + 64, cell, seed_size[used], max_size,
                          size_cells=size_cells)
    rec = _RECORDS is not None and weights is not None
    R = np.zeros((6 * max_steps + 1000 if rec else 0, 8 + STATE_DIM))
    W = dummy_weights() if weights is None else weights
    run = run_rules if weights is None else run_learned
    for grown in range(GRID_GROWTHS + 1):
        run(S, max_steps, 40 * max_steps + 100_000, W, R)
        if S[12][C_STATUS] != F.STATUS_GRID_FULL or grown == GRID_GROWTHS:
            break
        S = F.grow_grid(S)   # and resume where it stopped (the steps and records carry on)
    if rec:
        _RECORDS.append(R[:int(S[12][C_REC])].copy())
    C = S[12]
    P, FN, LP, Q = S[0], S[2], S[4], S[5]
    nq = int(C[C_NQ])
    n_new = int(C[F.C_NP]) - len(used)
    gmap = np.concatenate([used, n_in + np.arange(n_new)])
    remaining = []
    if C[C_RESULT] != RESULT_DONE:
        for li in range(int(C[F.C_NL])):
            if LP[li, L_ALIVE] == 1:
                ids = []
                h = LP[li, L_HEAD]
                x = h
                while True:
                    ids.append(int(gmap[FN[x, V]]))
                    x = FN[x, NEXT]
                    if x == h or len(ids) > len(FN):
                        break
                remaining.append(np.array(ids, np.int64))
    names = {1: "type1", 2: "type2", 3: "type3", 4: "type4", 5: "snap", 6: "bridge",
             7: "split", 8: "close"}
    return EngineResult(
        points=np.vstack([points, P[len(used): int(C[F.C_NP])]]),
        quads=gmap[Q[:nq]],
        steps=int(C[C_STEPS]),
        fallbacks={
            "next_proposal": int(C[C_FB_NEXT]),
            "vertex_rejected": int(C[C_FB_REJECT]),
            "relaxed_quality": int(C[C_FB_RELAX1]),
            "any_valid": int(C[C_FB_RELAX2]),
            "front_split": int(C[C_FB_SPLIT]),
            "rules_fallback": int(C[C_FB_RULES]),
            "step_bound": int(C[C_RESULT] in (RESULT_STEPS, RESULT_OVERFLOW)),
        },
        type_counts={names[t]: int(C[C_TYPES + t]) for t in names},
        remaining=remaining,
    )
