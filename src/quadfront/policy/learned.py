"""The learned policy inside the engine: pi_a .. pi_d propose, the rules back them up.

For a candidate P0 the state vector (state.py) goes through pi_a (accept or
reject the reference vertex), pi_b (the update type), and pi_c / pi_d (the new
vertices of types 1 and 4, in normalised polar coordinates). The network's
types come first, most probable first; the rule proposals follow as the
fallback, so when the guard rejects every network proposal the step still
happens and is counted (``rules_fallback``). Proposal rows are the same as the
rules' (policy/rules.py), with ``COL_SRC`` = ``SRC_NET`` for a network proposal. The
kernel registers twice: ``sl`` and ``rl`` differ by their shipped weights file.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..engine.front import size_at
from ..engine.protocol import (
    C_FB_RULES,
    COL_K,
    COL_NODE,
    COL_SCORE,
    COL_SRC,
    COL_TYPE,
    COL_X1,
    COL_X2,
    COL_Y1,
    COL_Y2,
    L_COUNT,
    LOOP,
    NEXT,
    PREV,
    SRC_NET,
    SRC_RULES,
    T_LEFT,
    T_ONE,
    T_RIGHT,
    T_TWO,
    V,
)
from .net import mlp_forward, softmax_inplace
from .registry import Bound, register
from .rules import rules_propose, score_quad
from .state import STATE_DIM, decode_vertex, encode_vertex, state_vector

NET_FLOOR = 0.15  # a network quad below this squareness is not proposed (the rules take over)
SIZE_BAND = (0.7, 1.4)  # new edges relative to the target size (see _sized)


@njit(cache=True)
def _quad_of(S, n, t, x1, y1, x2, y2, q, nodes):
    P, FN = S.P, S.FN
    r1 = FN[n, NEXT]
    l1 = FN[n, PREV]
    if t == T_ONE:
        ids = (l1, n, r1, -1)
    elif t == T_RIGHT:
        ids = (l1, n, r1, FN[r1, NEXT])
    elif t == T_LEFT:
        ids = (FN[l1, PREV], l1, n, r1)
    else:
        ids = (n, r1, -1, -1)
    for k in range(4):
        nodes[k] = ids[k]
        if ids[k] >= 0:
            v = FN[ids[k], V]
            q[k, 0] = P[v, 0]
            q[k, 1] = P[v, 1]
    if t == T_ONE:
        q[3, 0] = x1
        q[3, 1] = y1
    elif t == T_TWO:
        q[2, 0] = x1
        q[2, 1] = y1
        q[3, 0] = x2
        q[3, 1] = y2


@njit(cache=True)
def _sized(S, va, vb, x, y, ht):
    """Keep the network's direction but bound the new edges to [0.7, 1.4] x the target size.

    The networks place vertices from the teacher's local sizes; without this bound a small
    bias compounds row after row (the mesh drifts finer or coarser than asked for).
    """
    P = S.P
    ax, ay = P[va, 0], P[va, 1]
    d = math.hypot(x - ax, y - ay)
    if d <= 0.0:
        return x, y
    f = 1.0
    if d < SIZE_BAND[0] * ht:
        f = SIZE_BAND[0] * ht / d
    elif d > SIZE_BAND[1] * ht:
        f = SIZE_BAND[1] * ht / d
    return ax + f * (x - ax), ay + f * (y - ay)


@njit(cache=True)
def _mix_dirichlet(p, eta, alpha):
    """p <- eta p + (1 - eta) Dir(alpha) in place (a Dirichlet draw is normalised gammas)."""
    m = p.shape[0]
    g = np.empty(m)
    s = 0.0
    for i in range(m):
        g[i] = np.random.gamma(alpha, 1.0)
        s += g[i]
    for i in range(m):
        d = g[i] / s if s > 0.0 else 1.0 / m
        p[i] = eta * p[i] + (1.0 - eta) * d


@njit(cache=True)
def seed_noise(seed):
    """Seed numba's generator (the exploration noise of ``net_propose``)."""
    np.random.seed(seed)


@njit(cache=True, inline="always")
def accept_probabilities(S, n, buf, W, X):
    """pi_a's (reject, accept) probabilities for front node n, a view into X's outputs;
    the state vector of n is left in X[0] for the other networks."""
    x, h, u, out = X[0], X[1], X[2], X[3]
    state_vector(S, n, x, buf)
    o2 = out[:2]
    mlp_forward(x, W[0], W[1], o2, h, u)
    softmax_inplace(o2)
    return o2


@njit(cache=True, inline="always")
def type_probabilities(W, X):
    """pi_b's probabilities of types 1-4 for the state in X[0], a view into X's outputs."""
    x, h, u, out = X[0], X[1], X[2], X[3]
    o4 = out[:4]
    mlp_forward(x, W[2], W[3], o4, h, u)
    softmax_inplace(o4)
    return o4


@njit(cache=True)
def net_propose(S, n, PR, buf, relax, W, X):
    """Fill PR with the network's proposals (best first) followed by the rules'; return the count.

    At relax level 0 a candidate pi_a rejects gets no proposal (it goes to the back of
    the heap, as the paper's Algorithm 1); at higher levels the networks still rank
    first but pi_a no longer vetoes. With exploration noise (``W[8]``, eta < 1) pi_a's
    accept and pi_b's first type are sampled from the noisy probabilities (with a fourth
    noise entry > 0, the most probable of them is taken instead).
    ``X[3][7]`` is set to pi_a's verdict (1 accept, 0 reject) for the decision log.
    """
    noise = W[8]
    eta = noise[0]
    explore = eta < 1.0
    greedy = explore and noise.shape[0] > 3 and noise[3] > 0.0  # argmax of the noisy p
    out = X[3]
    o2 = accept_probabilities(S, n, buf, W, X)
    if explore:
        _mix_dirichlet(o2, eta, noise[1])
        if relax == 0 and (o2[1] < 0.5 if greedy else np.random.random() >= o2[1]):
            out[7] = 0.0
            return 0
    elif relax == 0 and o2[1] < 0.5:
        out[7] = 0.0
        return 0
    out[7] = 1.0
    o4 = type_probabilities(W, X)
    if explore:
        _mix_dirichlet(o4, eta, noise[1])
    probs = o4.copy()
    first = -1
    if explore and not greedy:  # sample the first type; the others follow most probable first
        r = np.random.random()
        acc = 0.0
        for i in range(4):
            acc += probs[i]
            if r < acc:
                first = i
                break
    return type_rows(S, n, PR, buf, relax, W, X, probs, first, explore)


@njit(cache=True)
def type_rows(S, n, PR, buf, relax, W, X, probs, first, lead):
    """Proposal rows of the types in ``probs`` (pi_b's, consumed), most probable first, then
    the rules' rows; returns the count.

    ``first`` >= 0 puts that type (0-3) first whatever its probability; ``lead`` gives the
    first row the score 2 (a sampled or forced type goes first). pi_c / pi_d place the new
    vertices of types 1 and 4 (with N(0, sigma2) noise when ``W[8]`` explores).
    """
    FN, LP = S.FN, S.LP
    x, h, u, out = X[0], X[1], X[2], X[3]
    pc, tc, pd, td, noise = W[4], W[5], W[6], W[7], W[8]
    explore, sigma = noise[0] < 1.0, math.sqrt(noise[2])
    count = LP[FN[n, LOOP], L_COUNT]
    q = np.empty((4, 2))
    nodes = np.empty(4, np.int64)
    fin = np.zeros(4, np.int64)
    P = S.P
    ht = size_at(S, P[FN[n, V], 0], P[FN[n, V], 1])
    k = 0
    for _rank in range(4):
        t = int(np.argmax(probs)) + 1
        if _rank == 0 and first >= 0:
            t = first + 1
        p = probs[t - 1]
        probs[t - 1] = -1.0
        if p < 0.02 and not (_rank == 0 and first >= 0):
            break
        if (t == T_RIGHT or t == T_LEFT) and count < 6:
            continue
        x1 = y1 = x2 = y2 = 0.0
        if t == T_ONE:
            o2c = out[:2]
            mlp_forward(x, pc, tc, o2c, h, u)
            if explore:
                for i in range(2):
                    o2c[i] += sigma * np.random.standard_normal()
            x1, y1 = decode_vertex(S, n, o2c[0], o2c[1])
            x1, y1 = _sized(S, FN[FN[n, NEXT], V], FN[FN[n, PREV], V], x1, y1, ht)
        elif t == T_TWO:
            o4d = out[:4]
            mlp_forward(x, pd, td, o4d, h, u)
            if explore:
                for i in range(4):
                    o4d[i] += sigma * np.random.standard_normal()
            x1, y1 = decode_vertex(S, n, o4d[0], o4d[1])
            x2, y2 = decode_vertex(S, n, o4d[2], o4d[3])
            x1, y1 = _sized(S, FN[FN[n, NEXT], V], -1, x1, y1, ht)
            x2, y2 = _sized(S, FN[n, V], -1, x2, y2, ht)
        _quad_of(S, n, t, x1, y1, x2, y2, q, nodes)
        fin[:] = 0
        if t == T_ONE:
            fin[1] = 1
        elif t == T_RIGHT or t == T_LEFT:
            fin[1] = 1
            fin[2] = 1
        s = score_quad(S, q, nodes, fin, ht)
        if s < NET_FLOOR:
            continue
        PR[k, COL_TYPE] = t
        PR[k, COL_SCORE] = 2.0 if _rank == 0 and lead else 1.0 + p
        PR[k, COL_X1] = x1
        PR[k, COL_Y1] = y1
        PR[k, COL_X2] = x2
        PR[k, COL_Y2] = y2
        PR[k, COL_NODE] = -1
        PR[k, COL_K] = 0
        PR[k, COL_SRC] = SRC_NET
        k += 1
    # the rules as the fallback, after the network's rows
    m = rules_propose(S, n, PR[k:], buf, relax)
    for i in range(k, k + m):
        PR[i, COL_SRC] = SRC_RULES
    return k + m


# ---------------------------------------------------------------- the protocol's kernels


@njit(cache=True)
def record(S, n, X, kind, label, PR, i):
    """One decision row into the log X[4] (count in X[5][0]); a full log drops the row.

    Row: kind (0 pi_a, 1 pi_b), label (accept, or type - 1), the new vertices of row i in
    ``encode_vertex`` coordinates (types 1 and 4), the reference vertex P0 (the engine's
    coordinates), then the state X[0].
    """
    R, RN, x = X[4], X[5], X[0]
    k = RN[0]
    if k >= R.shape[0]:
        return
    R[k, 0] = kind
    R[k, 1] = label
    R[k, 2:6] = 0.0
    if kind == 1:
        t = int(PR[i, COL_TYPE])
        if t == T_ONE or t == T_TWO:
            R[k, 2], R[k, 3] = encode_vertex(S, n, PR[i, COL_X1], PR[i, COL_Y1])
        if t == T_TWO:
            R[k, 4], R[k, 5] = encode_vertex(S, n, PR[i, COL_X2], PR[i, COL_Y2])
    v = S.FN[n, V]
    R[k, 6] = S.P[v, 0]
    R[k, 7] = S.P[v, 1]
    R[k, 8:] = x[:R.shape[1] - 8]
    RN[0] = k + 1


@njit(cache=True, inline="always")
def propose(S, n, PR, buf, relax, W, X):
    """The learned propose kernel: ``net_propose``, pi_a's verdict at relax 0 logged."""
    cnt = net_propose(S, n, PR, buf, relax, W, X)
    if relax == 0:
        record(S, n, X, 0, X[3][7], PR, -1)
    return cnt


@njit(cache=True, inline="always")
def commit(S, n, PR, best, W, X):
    """The accepted row: counted as ``rules_fallback`` when the rules proposed it, else logged."""
    if PR[best, COL_SRC] == SRC_RULES:
        S.C[C_FB_RULES] += 1
    else:
        record(S, n, X, 1, PR[best, COL_TYPE] - 1.0, PR, best)


# ---------------------------------------------------------------- Python side


class Recording:
    """The learned policy's weights, logging its decisions: pass as ``mesh(weights=...)``.

    ``weights`` is what ``mesh``'s ``weights`` takes (None: the policy's shipped file);
    after the call ``rows()`` holds one array (rows, 8 + STATE_DIM) per region the learned
    policy meshed, in ``record``'s layout.
    """

    def __init__(self, weights=None):
        self.weights = weights
        self._logs: list[tuple[np.ndarray, np.ndarray]] = []

    def rows(self) -> list[np.ndarray]:
        return [R[:int(RN[0])].copy() for R, RN in self._logs]


def scratch(W: tuple, max_steps: int, log: Recording | None = None) -> tuple:
    """The kernels' work arrays X for one region: state, two hidden vectors, outputs (wide
    enough for every network in W), the decision log (rows only with ``log``) and its count."""
    width = 8 + max(W[1][:, 1].max(), W[3][:, 1].max(), W[5][:, 1].max(), W[7][:, 1].max(),
                    W[1][:, 2].max(), W[3][:, 2].max(), W[5][:, 2].max(), W[7][:, 2].max())
    R = np.zeros((6 * max_steps + 1000 if log is not None else 0, 8 + STATE_DIM))
    RN = np.zeros(1, np.int64)
    if log is not None:
        log._logs.append((R, RN))
    return (np.zeros(width), np.zeros(width), np.zeros(width), np.zeros(8), R, RN)


def engine_arrays(policy: str, weights=None) -> tuple:
    """The arrays W of the learned kernel: ``weights`` a weights ``.npz`` path, a
    ``PolicyWeights`` or the tuple itself (``PolicyWeights.arrays(noise)``); None the
    shipped file of ``policy`` ("sl" or "rl")."""
    from .net import PolicyWeights, load_weights

    if isinstance(weights, tuple):
        return weights
    if isinstance(weights, PolicyWeights):
        return weights.arrays()
    if weights is None:
        return load_weights(policy=policy).arrays()
    return load_weights(weights).arrays()


def binder(policy: str):
    """The ``bind`` of the learned kernel with the shipped weights of ``policy`` (``register``)."""
    def bind(kernel: int, weights=None) -> Bound:
        log = weights if isinstance(weights, Recording) else None
        W = engine_arrays(policy, log.weights if log is not None else weights)
        return Bound(kernel, W, lambda W, max_steps: scratch(W, max_steps, log))
    return bind


register("sl", propose, commit, bind=binder("sl"),
         doc="the learned kernel with the supervised weights (policy/weights/sl.npz)")
register("rl", propose, commit, bind=binder("rl"),
         doc="the learned kernel with the reinforcement-learned weights (policy/weights/rl.npz)")
