"""Front updates: apply an accepted proposal row, close loops of four edges, fix loop ids.

``apply_update`` changes the front by one update type (``protocol.T_*``) and records the
quad; a split of one loop into two or a merge of two (types 5-7) relabels the smaller part
(``_split_fix``, ``_merge_fix``), and a loop left with two edges is dropped.

The per-type functions, ``apply`` and ``try_close`` are ``inline="always"``: compiled
separately, each re-optimised the heap and grid code it calls, and the cold first mesh took
a fifth longer (docs/internals.md, "Measured").
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .front import add_quad, kill_loop, kill_node, new_loop, new_node, new_point, relabel_count, touch_edge
from .guard import guard
from .protocol import (ALIVE, C_FB_SPLIT, C_NN, C_TYPES, COL_K, COL_NODE, COL_TYPE, COL_X1, COL_X2,
                       COL_Y1, COL_Y2, L_ALIVE, L_COUNT, L_HEAD, LOOP, NEXT, PAR, PREV, T_BRIDGE,
                       T_CONNECT, T_LEFT, T_ONE, T_RIGHT, T_SNAP, T_TWO, V)


@njit(cache=True)
def _split_fix(S, a, b, loop, total):
    """Nodes a and b now lie on two cycles that were loop ``loop``: give the smaller a new id."""
    FN, LP = S.FN, S.LP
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
    relabel_count(S, small, nl)
    LP[nl, L_COUNT] = cnt
    LP[nl, L_HEAD] = small
    LP[loop, L_COUNT] = total - cnt
    LP[loop, L_HEAD] = b if small == a else a
    _check_small(S, nl)
    _check_small(S, loop)


@njit(cache=True)
def _merge_fix(S, entry, keep, other, total):
    """Relabel the nodes of ``other`` (a path starting at ``entry``) into ``keep``, re-alternating parity."""
    FN, LP = S.FN, S.LP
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
    FN, LP = S.FN, S.LP
    if LP[loop, L_ALIVE] == 1 and LP[loop, L_COUNT] <= 2:
        h = LP[loop, L_HEAD]
        if LP[loop, L_COUNT] == 2:
            kill_node(S, FN[h, NEXT])
        kill_node(S, h)
        kill_loop(S, loop)


@njit(cache=True, inline="always")
def try_close(S, loop, buf):
    """Close a loop of four edges by its quad when the guard accepts it."""
    P, FN, LP = S.P, S.FN, S.LP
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
    S.C[C_TYPES + 8] += 1
    return True


# ---------------------------------------------------------------- applying update types


@njit(cache=True, inline="always")
def apply(S, n, PR, i):
    """Apply proposal row i for reference node n (already accepted by the guard)."""
    t = int(PR[i, COL_TYPE])
    x1 = -1
    x2 = -1
    if t == T_ONE:
        x1 = new_point(S, PR[i, COL_X1], PR[i, COL_Y1])
        if x1 < 0:
            return
    elif t == T_TWO:
        x1 = new_point(S, PR[i, COL_X1], PR[i, COL_Y1])
        x2 = new_point(S, PR[i, COL_X2], PR[i, COL_Y2])
        if x2 < 0:
            return
    apply_update(S, n, t, x1, x2, int(PR[i, COL_NODE]), int(PR[i, COL_K]))


@njit(cache=True)
def apply_update(S, n, t, x1, x2, qn, k):
    """Update the front at reference node n by type t.

    ``x1``/``x2`` are the vertex ids of the new vertices (type 1: x1; type 4:
    x1 above P1r, x2 above P0), ``qn`` the front node used by types 5-7 and
    ``k`` the chain length of type 7. The replay of teacher meshes calls this
    with the teacher's own vertex ids.
    """
    S.C[C_TYPES + t] += 1
    if t == T_ONE:
        _type_one(S, n, x1)
    elif t == T_RIGHT:
        _type_right(S, n)
    elif t == T_LEFT:
        _type_left(S, n)
    elif t == T_TWO:
        _type_two(S, n, x1, x2)
    elif t == T_SNAP:
        _snap(S, n, qn)
    elif t == T_BRIDGE:
        _bridge(S, n, qn)
    elif t == T_CONNECT:
        _connect(S, n, qn, k)


@njit(cache=True, inline="always")
def _type_one(S, n, x):
    """Type 1: the quad (P1l, P0, P1r, x); P0's node moves to the new vertex x."""
    FN, LP = S.FN, S.LP
    r1 = FN[n, NEXT]
    l1 = FN[n, PREV]
    add_quad(S, FN[l1, V], FN[n, V], FN[r1, V], x)
    FN[n, V] = x
    touch_edge(S, l1)
    touch_edge(S, n)
    touch_edge(S, r1)
    LP[FN[n, LOOP], L_HEAD] = n


@njit(cache=True, inline="always")
def _type_right(S, n):
    """Type 2: the quad (P1l, P0, P1r, P2r) closes P0 and P1r."""
    FN, LP = S.FN, S.LP
    r1 = FN[n, NEXT]
    l1 = FN[n, PREV]
    loop = FN[n, LOOP]
    r2 = FN[r1, NEXT]
    add_quad(S, FN[l1, V], FN[n, V], FN[r1, V], FN[r2, V])
    kill_node(S, n)
    kill_node(S, r1)
    FN[l1, NEXT] = r2
    FN[r2, PREV] = l1
    LP[loop, L_COUNT] -= 2
    LP[loop, L_HEAD] = l1
    touch_edge(S, l1)
    touch_edge(S, r2)
    _check_small(S, loop)


@njit(cache=True, inline="always")
def _type_left(S, n):
    """Type 3: the quad (P2l, P1l, P0, P1r) closes P1l and P0: type 2 at P1l."""
    _type_right(S, S.FN[n, PREV])


@njit(cache=True, inline="always")
def _type_two(S, n, x1, x2):
    """Type 4: the quad (P0, P1r, x1, x2) on the edge P0-P1r; x2, x1 join the front."""
    FN, LP = S.FN, S.LP
    r1 = FN[n, NEXT]
    loop = FN[n, LOOP]
    add_quad(S, FN[n, V], FN[r1, V], x1, x2)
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


@njit(cache=True, inline="always")
def _snap(S, n, qn):
    """Type 5: type 1 whose new vertex is the front vertex of node qn (fronts meet)."""
    FN, LP = S.FN, S.LP
    r1 = FN[n, NEXT]
    l1 = FN[n, PREV]
    loop = FN[n, LOOP]
    qloop = FN[qn, LOOP]
    add_quad(S, FN[l1, V], FN[n, V], FN[r1, V], FN[qn, V])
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


@njit(cache=True, inline="always")
def _bridge(S, n, qa):
    """Type 6: type 4 whose new vertices are the front edge of node qa (a bridge)."""
    FN, LP = S.FN, S.LP
    r1 = FN[n, NEXT]
    loop = FN[n, LOOP]
    qb = FN[qa, NEXT]
    qloop = FN[qa, LOOP]
    add_quad(S, FN[n, V], FN[r1, V], FN[qa, V], FN[qb, V])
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


@njit(cache=True, inline="always")
def _chain_nodes(S, first, verts, k, loop, backwards):
    """New front nodes on ``verts[1:k]`` after node ``first`` (from k - 1 down to 1 when
    ``backwards``), parity alternating; returns the last one, -1 on overflow."""
    FN = S.FN
    prevn = first
    for i in range(1, k):
        j = k - i if backwards else i
        c = new_node(S, verts[j], loop)
        if c < 0:
            return -1
        FN[prevn, NEXT] = c
        FN[c, PREV] = prevn
        FN[c, PAR] = 1 - FN[prevn, PAR]
        prevn = c
    return prevn


@njit(cache=True, inline="always")
def _connect(S, n, qn, k):
    """Type 7: a chain of k edges from P0 to the front vertex of node qn splits or merges loops."""
    P, FN, LP, C = S.P, S.FN, S.LP, S.C
    r1 = FN[n, NEXT]
    loop = FN[n, LOOP]
    v0 = FN[n, V]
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
    prevn = _chain_nodes(S, n, verts, k, qloop, False)
    if prevn < 0:
        return
    qa_node = new_node(S, vq, qloop)
    if qa_node < 0:
        return
    FN[prevn, NEXT] = qa_node
    FN[qa_node, PREV] = prevn
    FN[qa_node, PAR] = FN[qn, PAR]
    FN[qa_node, NEXT] = old_qnext
    FN[old_qnext, PREV] = qa_node
    # cycle B: qn -> c'_{k-1} .. c'_1 -> nB -> r1
    prevn = _chain_nodes(S, qn, verts, k, qloop, True)
    if prevn < 0:
        return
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
