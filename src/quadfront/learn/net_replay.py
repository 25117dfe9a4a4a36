"""The ranking policy's rows from a finished mesh: replay the front over it, label candidates.

The teacher is a mesh as ``quadfront.mesh`` makes it (front, smoothing, repatches and the
topological clean-up), or any valid quad mesh of the domain: the advancing front is replayed
over its quads as ``learn.replay`` replays Gmsh's (the teacher's vertices addressed by their
own ids), and at each reference vertex P0 the ranking policy's candidates are built on the
replayed front (``policy.ranker.offer``). The teacher's quad on the edge P0 -> P1r names the
label: types 2 and 3 exactly, a snap (5) or a bridge (6) by the front node the teacher's
quad uses, types 1 and 4 by the candidate whose new vertices are nearest the teacher's (within
half the target size). A step with no candidate of the teacher's kind is replayed without a
row; a teacher quad that needs another reference vertex sends P0 to the back of the heap.
Rows have the layout of ``policy.ranker.RankRecording``.
"""
from __future__ import annotations

import math

import numpy as np

from ..engine import front as F
from ..engine.advance import REJECT_KEY
from ..engine.front import heap_push
from ..engine.protocol import (
    ALIVE,
    C_ALIVE_LOOPS,
    C_NN,
    COL_NODE,
    COL_TYPE,
    COL_X1,
    COL_X2,
    COL_Y1,
    COL_Y2,
    L_COUNT,
    LOOP,
    NEXT,
    NQUAD,
    PR_COLS,
    PR_ROWS,
    PREV,
    T_BRIDGE,
    T_LEFT,
    T_ONE,
    T_RIGHT,
    T_SNAP,
    T_TWO,
    V,
)
from ..engine.update import apply_update
from ..policy.ranker import STEP_DIM, RankRecording, log_step, offer, scratch
from .replay import pop_reference


def boundary_loops(points: np.ndarray, quads: np.ndarray) -> list[np.ndarray]:
    """The mesh's boundary loops, interior on the left (edges used by one quad, in its order)."""
    count: dict[tuple[int, int], int] = {}
    for q in quads.tolist():
        for k in range(4):
            a, b = q[k], q[(k + 1) % 4]
            key = (min(a, b), max(a, b))
            count[key] = count.get(key, 0) + 1
    nxt: dict[int, int] = {}
    for q in quads.tolist():
        for k in range(4):
            a, b = q[k], q[(k + 1) % 4]
            if count[(min(a, b), max(a, b))] == 1:
                nxt[a] = b
    loops, seen = [], set()
    for s in nxt:
        if s in seen:
            continue
        lp, v = [], s
        while v not in seen:
            seen.add(v)
            lp.append(v)
            v = nxt[v]
        loops.append(np.array(lp, np.int64))
    return loops


def replay_rows(points: np.ndarray, quads: np.ndarray, size: float
                ) -> tuple[np.ndarray, np.ndarray, dict]:
    """(step rows, candidate rows, stats) of the replay over the mesh (points, quads) meshed
    at element size ``size``; one region (the mesh's own boundary loops)."""
    quads = np.asarray(quads, np.int64)
    loops = boundary_loops(points, quads)
    ids = np.concatenate(loops)
    lo, hi = points[ids].min(0), points[ids].max(0)
    center, scale = 0.5 * (lo + hi), float(max(hi - lo))
    P = (np.asarray(points, float) - center) / scale
    ss = np.full(len(P), size / scale)
    for lp in loops:   # the seed size at a boundary vertex: its two edges' mean
        e = np.linalg.norm(np.roll(P[lp], -1, axis=0) - P[lp], axis=1)
        ss[lp] = 0.5 * (e + np.roll(e, 1))
    boundary = np.zeros(len(P), np.int64)
    boundary[ids] = 1
    cell = 2.0 * float(np.median(ss[ids]))
    S = F.new_front(P, boundary, loops, len(P) + 16, len(quads) + 16, cell, ss, size / scale)
    FN, FANG, LP, C = S.FN, S.FANG, S.LP, S.C
    edge_quad = {}
    for qi, q in enumerate(quads.tolist()):
        for k in range(4):
            edge_quad[(q[k], q[(k + 1) % 4])] = (qi, k)
    used = np.zeros(len(quads), bool)
    rec = RankRecording(teacher=True)
    W = (np.zeros((1, STEP_DIM)),)
    X = scratch(W, len(quads) + 16, rec)
    PR = np.zeros((PR_ROWS, PR_COLS))
    buf = np.empty(4096, np.int64)
    stats = {"quads": len(quads), "replayed": 0, "rows": 0, "unmatched": 0, "rejected": 0,
             "stuck": False, "types": {}}
    progressed = True
    while C[C_ALIVE_LOOPS] > 0:
        n, stamp, progressed = pop_reference(S, progressed)
        if n < 0:
            stats["stuck"] = True
            break
        r1, l1 = FN[n, NEXT], FN[n, PREV]
        r2, l2 = FN[r1, NEXT], FN[l1, PREV]
        v0, vr, vl, vr2, vl2 = (int(FN[n, V]), int(FN[r1, V]), int(FN[l1, V]),
                                int(FN[r2, V]), int(FN[l2, V]))
        hit = edge_quad.get((v0, vr))
        if hit is None or used[hit[0]]:
            stats["stuck"] = True
            break
        qi, k = hit
        q = quads[qi]
        a, b = int(q[(k + 2) % 4]), int(q[(k + 3) % 4])
        loop = FN[n, LOOP]
        if LP[loop, L_COUNT] == 4 and FN[r2, NEXT] == l1 and b == vl and a == vr2:
            apply_update(S, n, 2, -1, -1, -1, 0)   # the loop's last quad (the engine closes it)
            used[qi] = True
            progressed = True
            continue
        t, qn = _teacher_update(S, n, a, b, vl, vr2, vl2, boundary, used, quads)
        if t == 0:
            stats["rejected"] += 1
            heap_push(S, REJECT_KEY + FANG[n], n, stamp)
            continue
        m, _ = offer(S, n, PR, buf, 0, X, False)
        label = _match(PR, m, t, qn, P, a, b, size / scale)
        if label >= 0:
            log_step(S, n, PR, m, label, buf, 0, X)
        else:
            stats["unmatched"] += 1
        apply_update(S, n, t, a if t in (T_ONE, T_TWO) else -1, b if t == T_TWO else -1, qn, 0)
        used[qi] = True
        progressed = True
        stats["types"][t] = stats["types"].get(t, 0) + 1
    stats["replayed"] = int(used.sum())
    Srows, Crows = rec.steps()
    stats["rows"] = len(Srows)
    return Srows, Crows, stats


def _front_node(S, v: int) -> int:
    """An alive front node at vertex v, or -1."""
    FN = S.FN
    nn = int(S.C[C_NN])
    hit = np.flatnonzero((FN[:nn, V] == v) & (FN[:nn, ALIVE] == 1))
    return int(hit[0]) if len(hit) == 1 else -1


def _teacher_update(S, n, a, b, vl, vr2, vl2, boundary, used, quads) -> tuple[int, int]:
    """The update (type, front node) that makes the teacher's quad (P0, P1r, a, b), or (0, -1)."""
    FN = S.FN
    a_front = _front_node(S, a)
    b_front = _front_node(S, b)
    if b == vl:
        if a == vr2:
            return T_RIGHT, -1
        if a == vl2:
            return T_LEFT, -1
        if a_front < 0 and boundary[a] == 0 and not _touched(S, a):
            return T_ONE, -1
        if a_front >= 0 and a_front not in (n, FN[n, NEXT], FN[n, PREV]):
            return T_SNAP, a_front
        return 0, -1
    if a_front < 0 and b_front < 0 and boundary[a] == 0 and boundary[b] == 0 \
            and not _touched(S, a) and not _touched(S, b):
        return T_TWO, -1
    if a_front >= 0 and b_front >= 0 and FN[a_front, NEXT] == b_front \
            and b_front not in (n, FN[n, NEXT]) and a_front != FN[FN[n, NEXT], NEXT]:
        return T_BRIDGE, a_front
    return 0, -1


def _touched(S, v: int) -> bool:
    """Whether vertex v already has a quad (it left the front, or is inside the mesh made)."""
    return bool(S.VI[v, NQUAD] > 0)


def _match(PR, m, t, qn, P, a, b, h) -> int:
    """The candidate among PR[:m] that makes the teacher's update, or -1."""
    best, bd = -1, 0.5 * h
    for i in range(m):
        ti = int(PR[i, COL_TYPE])
        if ti != t:
            continue
        if t in (T_RIGHT, T_LEFT):
            return i
        if t in (T_SNAP, T_BRIDGE):
            if int(PR[i, COL_NODE]) == qn:
                return i
            continue
        d = math.hypot(PR[i, COL_X1] - P[a, 0], PR[i, COL_Y1] - P[a, 1])
        if t == T_TWO:
            d = max(d, math.hypot(PR[i, COL_X2] - P[b, 0], PR[i, COL_Y2] - P[b, 1]))
        if d < bd:
            best, bd = i, d
    return best

