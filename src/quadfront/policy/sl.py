"""The learned policy inside the engine: pi_a .. pi_d propose, the rules back them up.

For a candidate P0 the state vector (state.py) goes through pi_a (accept or
reject the reference vertex), pi_b (the update type), and pi_c / pi_d (the new
vertices of types 1 and 4, in normalised polar coordinates). The network's
types come first, most probable first; the rule proposals follow as the
fallback, so when the guard rejects every network proposal the step still
happens and is counted (``rules_fallback``). Proposal rows are the same as the
rules' (policy/rules.py), with column 8 = 1 for a network proposal.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..front import L_COUNT, LOOP, NEXT, PREV, V, size_at
from ..state import decode_vertex, state_vector
from .net import mlp_forward, softmax_inplace
from .rules import T_LEFT, T_ONE, T_RIGHT, T_TWO, rules_propose, score_quad

NET_FLOOR = 0.15  # a network quad below this squareness is not proposed (the rules take over)
SIZE_BAND = (0.7, 1.4)  # new edges relative to the target size (see _sized)
SRC_COL = 8


@njit(cache=True)
def _quad_of(S, n, t, x1, y1, x2, y2, q, nodes):
    P, FN = S[0], S[2]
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
    P = S[0]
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


@njit(cache=True)
def net_propose(S, n, PR, buf, relax, W, x, h, u, out):
    """Fill PR with the network's proposals (best first) followed by the rules'; return the count.

    At relax level 0 a candidate pi_a rejects gets no proposal (it goes to the back of
    the heap, as the paper's Algorithm 1); at higher levels the networks still rank
    first but pi_a no longer vetoes. With exploration noise (``W[8]``, eta < 1) pi_a's
    accept and pi_b's first type are sampled from the noisy probabilities (with a fourth
    noise entry > 0, the most probable of them is taken instead).
    ``out[7]`` is set to pi_a's verdict (1 accept, 0 reject) for the engine's recorder.

    A counterfactual episode (``force_noise``) changes one decision: noise entries 4-6 are
    the index of the relax-0 candidate to change (counted over the whole ``mesh`` call in
    entry 6), and what changes (0: pi_a's verdict is reversed; 1: pi_b's second most
    probable type goes first).
    """
    FN, LP = S[2], S[4]
    pa, ta, pb, tb, pc, tc, pd, td, noise = W
    eta, sigma = noise[0], math.sqrt(noise[2])
    explore = eta < 1.0
    greedy = explore and noise.shape[0] > 3 and noise[3] > 0.0  # argmax of the noisy p
    forced = -1
    if relax == 0 and noise.shape[0] > 6:
        if noise[6] == noise[4]:
            forced = int(noise[5])
        noise[6] += 1.0
    state_vector(S, n, x, buf)
    o2 = out[:2]
    mlp_forward(x, pa, ta, o2, h, u)
    softmax_inplace(o2)
    if forced == 0:  # the reversed verdict
        if o2[1] >= 0.5:
            out[7] = 0.0
            return 0
    elif explore:
        _mix_dirichlet(o2, eta, noise[1])
        if relax == 0 and (o2[1] < 0.5 if greedy else np.random.random() >= o2[1]):
            out[7] = 0.0
            return 0
    elif relax == 0 and o2[1] < 0.5:
        out[7] = 0.0
        return 0
    out[7] = 1.0
    o4 = out[:4]
    mlp_forward(x, pb, tb, o4, h, u)
    softmax_inplace(o4)
    if explore:
        _mix_dirichlet(o4, eta, noise[1])
    probs = o4.copy()
    first = -1
    if forced == 1:  # the second most probable type first
        b1 = int(np.argmax(probs))
        first = 0 if b1 != 0 else 1
        for i in range(4):
            if i != b1 and probs[i] > probs[first]:
                first = i
    if explore and not greedy:  # sample the first type; the others follow most probable first
        r = np.random.random()
        acc = 0.0
        for i in range(4):
            acc += probs[i]
            if r < acc:
                first = i
                break
    count = LP[FN[n, LOOP], L_COUNT]
    q = np.empty((4, 2))
    nodes = np.empty(4, np.int64)
    fin = np.zeros(4, np.int64)
    P = S[0]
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
        PR[k, 0] = t
        # a sampled or forced type goes first
        PR[k, 1] = 2.0 if _rank == 0 and (explore or first >= 0) else 1.0 + p
        PR[k, 2] = x1
        PR[k, 3] = y1
        PR[k, 4] = x2
        PR[k, 5] = y2
        PR[k, 6] = -1
        PR[k, 7] = 0
        PR[k, SRC_COL] = 1.0
        k += 1
    # the rules as the fallback, after the network's rows
    m = rules_propose(S, n, PR[k:], buf, relax)
    for i in range(k, k + m):
        PR[i, SRC_COL] = 0.0
    return k + m


def force_noise(index: int, change: int) -> tuple[float, ...]:
    """The noise vector of a counterfactual episode: no exploration noise, and the relax-0
    candidate number ``index`` (counted over the whole ``mesh`` call) decided otherwise:
    ``change`` 0 reverses pi_a's verdict, 1 puts pi_b's second most probable type first."""
    return (1.0, 0.0, 0.0, 0.0, float(index), float(change), 0.0)


def weights_tuple(w, noise=None) -> tuple:
    """The engine's arrays of a PolicyWeights (eight flat arrays and the noise vector)."""
    return w.arrays(noise)


def dummy_weights() -> tuple:
    """Placeholder arrays of the right types for the rules policy."""
    p = np.zeros(1)
    t = np.zeros((2, 3), np.int64)
    return (p, t, p, t, p, t, p, t, np.array((1.0, 0.0, 0.0)))


def scratch_size(W) -> int:
    return int(max(max(t[:, 1].max(), t[:, 2].max()) for t in W[1::2])) + 8

