"""The advancing loop (paper Algorithm 1): reference vertex, update type, guard, front update.

A policy only proposes (``protocol.propose``); the guard (``guard.py``) checks every proposed
quad best first, the policy is told which row was accepted (``protocol.commit``) and the
front is updated (``update.py``). A rejected proposal falls back to the next-best one, a
rejected reference vertex goes to the back of the heap, and when every vertex has been
rejected the thresholds relax (rules, then front splits); a loop that still cannot advance
is closed by the guaranteed construction of the fallbacks (``meshing`` calls them).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from . import front as F
from .front import edge_len, heap_key, heap_pop, heap_push
from .guard import clearance_factor, guard, guard_chain, proposal_quad
from .protocol import (
    ALIVE,
    C_ALIVE_LOOPS,
    C_FB_NEXT,
    C_FB_REJECT,
    C_FB_RELAX1,
    C_FB_RELAX2,
    C_NL,
    C_NP,
    C_NQ,
    C_POPS,
    C_RESULT,
    C_STATUS,
    C_STEPS,
    C_TYPES,
    COL_NODE,
    COL_SCORE,
    COL_TYPE,
    FALLBACK_SLOTS,
    L_ALIVE,
    L_COUNT,
    L_HEAD,
    LOOP,
    NEXT,
    PR_COLS,
    PR_ROWS,
    PREV,
    RESULT_DONE,
    RESULT_OVERFLOW,
    RESULT_PAUSED,
    RESULT_STEPS,
    RESULT_STUCK,
    STAMP,
    STATUS_GRID_FULL,
    STATUS_OK,
    T_CONNECT,
    TYPE_NAMES,
    V,
    Front,
    commit,
    propose,
)
from .update import apply, try_close

THRESH = (0.30, 0.10, 1e-12)   # quality a step needs at relax level 0, 1, 2
REJECT_KEY = 20.0              # heap key offset of a vertex rejected at one more relax level
CALLBACK_EVERY = 256           # steps between two calls of ``advance``'s callback


GRID_GROWTHS = 6
"""Times ``advance`` may double the front grid's entry store (``front.grow_grid``) and resume:
64x the store sized from the boundary, a few hundred MB at most on the densest inputs. The
step bound counts across the resumed runs; each run has its own candidate budget, so the
candidates examined stay bounded by (GRID_GROWTHS + 1) x ``max_pops``."""


_RUNS: dict[int, Callable] = {}


def _make_run(kernel: int):
    """``run`` for the policy kernels registered as ``kernel`` (``protocol.register_kernels``).

    ``kernel`` is a constant of the compiled function: the loop calls that policy's kernels
    and no other policy is compiled (a first run compiles only what it uses). Every variant
    shares one cache index, keyed by the constant, an int stable across processes (a
    closure over the kernels themselves would key the cache by a per-process object)."""

    @njit(cache=True)
    def run(S, max_steps, max_pops, pause_at, PR, W, X):
        """Advance the front until every loop is closed, it is stuck, or a bound is hit.

        ``max_steps`` bounds the front updates, ``max_pops`` the candidates examined; either
        ends the run with the loops left for the fallbacks (meshing always terminates).
        ``pause_at`` (steps) returns with ``RESULT_PAUSED``; calling again resumes.
        ``PR`` (PR_ROWS, PR_COLS) holds the proposal rows, ``W`` and ``X`` are the policy's
        arrays and scratch, passed to its kernels as they are.
        """
        FN, LP, C = S.FN, S.LP, S.C
        buf = np.empty(4096, np.int64)
        q = np.empty((4, 2))
        nodes = np.empty(4, np.int64)
        while True:
            if C[C_STATUS] != STATUS_OK:
                C[C_RESULT] = RESULT_OVERFLOW
                return
            if C[C_ALIVE_LOOPS] == 0:
                C[C_RESULT] = RESULT_DONE
                return
            if C[C_STEPS] >= max_steps or C[C_POPS] >= max_pops:
                C[C_RESULT] = RESULT_STEPS
                return
            if C[C_STEPS] >= pause_at:
                C[C_RESULT] = RESULT_PAUSED
                return
            C[C_POPS] += 1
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
            cnt = propose(kernel, S, n, PR, buf, relax, W, X)
            best = _select(S, n, PR, cnt, relax, buf, q, nodes)
            if best >= 0:
                if best > 0:
                    C[C_FB_NEXT] += 1
                if relax == 1:
                    C[C_FB_RELAX1] += 1
                elif relax == 2:
                    C[C_FB_RELAX2] += 1
                commit(kernel, S, n, PR, best, W, X)
                apply(S, n, PR, best)
                C[C_STEPS] += 1
            else:
                C[C_FB_REJECT] += 1
                heap_push(S, (relax + 1) * REJECT_KEY + heap_key(S, n), n, stamp)

    return run


@njit(cache=True, inline="always")
def _select(S, n, PR, cnt, relax, buf, q, nodes):
    """The best of the first ``cnt`` proposal rows the guard accepts (score times clearance
    factor at least ``THRESH[relax]``), or -1."""
    L = 0.5 * (edge_len(S, n) + edge_len(S, S.FN[n, PREV]))
    best = -1
    best_score = 0.0
    for i in range(cnt):
        raw = PR[i, COL_SCORE]
        if raw < THRESH[relax] or raw <= best_score:
            break
        t = int(PR[i, COL_TYPE])
        if t == T_CONNECT:
            adj = raw if guard_chain(S, n, int(PR[i, COL_NODE]), L, buf) else -1.0
        else:
            proposal_quad(S, n, PR, i, q, nodes)
            c = guard(S, q, nodes, L, buf, relax)
            adj = -1.0 if c < 0.0 else raw * clearance_factor(c)
        if adj >= THRESH[relax] and adj > best_score:
            best = i
            best_score = adj
    return best


def runner(kernel: int) -> Callable:
    """The compiled loop for the policy kernels registered as ``kernel`` (built once)."""
    if kernel not in _RUNS:
        _RUNS[kernel] = _make_run(kernel)
    return _RUNS[kernel]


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


def advance(points: np.ndarray, loops: list[np.ndarray], boundary: np.ndarray,
            *, expected_quads: int, cell: float, seed_size: np.ndarray,
            max_size: float, policy, size_cells: int = 1500,
            callback: Callable[[Front, int], None] | None = None, grading: float = 0.3,
            background=None, rows: tuple[float, float] = F.ROWS) -> EngineResult:
    """Mesh one region whose front loops (ids into ``points``) have even edge counts.

    ``points`` are in normalised coordinates (domain about 1 across). ``policy`` is a bound
    policy (``quadfront.policy.bind``): its kernel id, arrays ``W`` and ``scratch(W, steps)``.
    ``size_cells`` bounds the size-field grid (cells a side); ``grading`` is its slope and
    ``background`` the field it starts from, ``rows`` the bounds of a row's height
    (``front.new_front``). ``callback(front, step)`` is
    called every ``CALLBACK_EVERY`` steps and once at the end (the loop pauses and resumes;
    the mesh is the same with or without it); it must not change the front.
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
    S = F.new_front(lpts, boundary[used], lloops, nb + 2 * max_steps + 64,
                    max_steps + nb + 64, cell, seed_size[used], max_size, grading=grading,
                    size_cells=size_cells, background=background, rows=rows)
    run = runner(policy.kernel)
    W = policy.W
    X = policy.scratch(W, max_steps)
    every = CALLBACK_EVERY if callback is not None else max_steps
    for grown in range(GRID_GROWTHS + 1):
        PR = np.zeros((PR_ROWS, PR_COLS))
        S.C[C_POPS] = 0
        while True:
            run(S, max_steps, 40 * max_steps + 100_000, S.C[C_STEPS] + every, PR, W, X)
            if S.C[C_RESULT] != RESULT_PAUSED:
                break
            callback(S, int(S.C[C_STEPS]))
        if S.C[C_STATUS] != STATUS_GRID_FULL or grown == GRID_GROWTHS:
            break
        S = F.grow_grid(S)   # and resume where it stopped (the steps carry on)
    if callback is not None:
        callback(S, int(S.C[C_STEPS]))
    return _result(S, points, used, n_in)


def _result(S: Front, points: np.ndarray, used: np.ndarray, n_in: int) -> EngineResult:
    """The EngineResult of a finished run on the front S (local ids back to ``points``'s)."""
    C, P, FN, LP, Q = S.C, S.P, S.FN, S.LP, S.Q
    nq = int(C[C_NQ])
    n_new = int(C[C_NP]) - len(used)
    gmap = np.concatenate([used, n_in + np.arange(n_new)])
    remaining = []
    if C[C_RESULT] != RESULT_DONE:
        for li in range(int(C[C_NL])):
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
    fallbacks = {k: int(C[slot]) for k, slot in FALLBACK_SLOTS.items()}
    fallbacks["step_bound"] = int(C[C_RESULT] in (RESULT_STEPS, RESULT_OVERFLOW))
    return EngineResult(
        points=np.vstack([points, P[len(used): int(C[C_NP])]]),
        quads=gmap[Q[:nq]],
        steps=int(C[C_STEPS]),
        fallbacks=fallbacks,
        type_counts={name: int(C[C_TYPES + t]) for t, name in TYPE_NAMES.items()},
        remaining=remaining,
    )
