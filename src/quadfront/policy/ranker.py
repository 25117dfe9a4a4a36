"""The ranking policy ``net``: a network orders every candidate update, collisions included.

The rules' candidate generator (``rules.rules_propose``) builds the updates a paver knows at
the reference vertex P0: type 1 at several placements, types 2-4, and where fronts meet the
snaps (5), bridges (6) and front splits by a chain (7). A network, not the rules' score,
decides their order: it reads the paper's state vector of P0 (``state.py``), a context of
the front around P0 (``context``) and the features of each candidate (``candidate``), and
gives each candidate a logit; the engine's guard tries the candidates in that order. Every
decision the rules make (which update, including every collision) is the network's here;
the rules only list what is possible. A candidate below the step's quality threshold
(``advance.THRESH``) is not offered, as the rules' selection would not take it.

Weights (``policy/weights/net.npz``, ``save_ranker`` / ``load_ranker``): the inputs
standardised by ``mu`` / ``sd``, then

    h1 = relu(A [state, context] + B candidate + b1);  h2 = relu(W2 h1 + b2);  logit = w3 h2 + b3

(A's product is computed once per step, B's per candidate). ``mode`` 1 orders by the rules'
own score instead (the teacher: its meshes are the rules' meshes, bit for bit), so the same
kernel records the states the teacher visits and, in mode 0, the states the network visits
(DAgger) with the rules' choice as the label (``RankRecording``).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ..engine.advance import THRESH, _select
from ..engine.front import edge_len, grid_query, size_at
from ..engine.guard import guard, guard_chain, proposal_quad
from ..engine.protocol import (
    ALIVE,
    BFLAG,
    COL_K,
    COL_NODE,
    COL_SCORE,
    COL_SRC,
    COL_TYPE,
    L_COUNT,
    LOOP,
    NEXT,
    NQUAD,
    PR_COLS,
    PREV,
    SRC_NET,
    T_BRIDGE,
    T_CONNECT,
    T_LEFT,
    T_ONE,
    T_RIGHT,
    T_SNAP,
    T_TWO,
    V,
)
from ..errors import WeightsError
from ..geometry import corner_angle, quad_rs
from .net import WEIGHTS_DIR
from .registry import Bound, register
from .rules import rules_propose, sort_rows
from .state import STATE_DIM, state_vector

RANK_SCHEMA = "quadfront-ranker-weights"
RANK_VERSION = 1
FEATURE_SCHEMA = 1
CTX_DIM = 14
CAND_DIM = 19
STEP_DIM = STATE_DIM + CTX_DIM
VIEW = 2.5
"""The context sees the front within VIEW target sizes of P0."""


# ---------------------------------------------------------------- features


@njit(cache=True)
def context(S, n, relax, out, buf):
    """The front around node n (``CTX_DIM`` floats, written into ``out``); returns the count
    of front nodes ``grid_query`` left in ``buf`` (those within VIEW target sizes)."""
    P, FN, FANG, LP, VI = S.P, S.FN, S.FANG, S.LP, S.VI
    r1 = FN[n, NEXT]
    l1 = FN[n, PREV]
    v0 = FN[n, V]
    x0, y0 = P[v0, 0], P[v0, 1]
    ht = size_at(S, x0, y0)
    er = math.hypot(P[FN[r1, V], 0] - x0, P[FN[r1, V], 1] - y0)
    el = math.hypot(P[FN[l1, V], 0] - x0, P[FN[l1, V], 1] - y0)
    count = LP[FN[n, LOOP], L_COUNT]
    out[0] = FANG[n] / math.pi
    out[1] = FANG[r1] / math.pi
    out[2] = FANG[l1] / math.pi
    out[3] = math.log(count) / 6.0
    out[4] = 1.0 if count <= 8 else 0.0
    out[5] = float((count // 2) % 2)
    out[6] = min(ht / max(er, 1e-300), 4.0)
    out[7] = min(ht / max(el, 1e-300), 4.0)
    out[8] = 0.5 * relax
    # the front within VIEW sizes, apart from P0's own six edges
    R = VIEW * ht
    m = grid_query(S, x0 - R, y0 - R, x0 + R, y0 + R, buf)
    near = R
    cnt = 0
    ang = 0.0
    sharp = 0
    r2 = FN[r1, NEXT]
    l2 = FN[l1, PREV]
    for i in range(m):
        qn = buf[i]
        if FN[qn, ALIVE] != 1:
            continue
        vq = FN[qn, V]
        d = math.hypot(P[vq, 0] - x0, P[vq, 1] - y0)
        if d > R:
            continue
        cnt += 1
        ang += FANG[qn]
        if FANG[qn] < 0.67 * math.pi:
            sharp += 1
        if qn == n or qn == r1 or qn == l1 or qn == r2 or qn == l2:
            continue
        if d < near:
            near = d
    out[9] = near / ht
    out[10] = cnt / 10.0
    out[11] = float(VI[v0, BFLAG])
    out[12] = ang / (cnt * math.pi) if cnt > 0 else 1.0
    out[13] = sharp / cnt if cnt > 0 else 0.0
    return m


@njit(cache=True)
def candidate(S, n, PR, i, ht, L, q, nodes, out, buf, nb):
    """The features of proposal row i (``CAND_DIM`` floats, written into ``out``); ``buf[:nb]``
    are the front nodes near P0 (``context``)."""
    P, FN, FANG, VI = S.P, S.FN, S.FANG, S.VI
    t = int(PR[i, COL_TYPE])
    out[:] = 0.0
    out[t - 1] = 1.0
    out[7] = PR[i, COL_SCORE]
    v0 = FN[n, V]
    x0, y0 = P[v0, 0], P[v0, 1]
    if t == T_CONNECT:
        qn = int(PR[i, COL_NODE])
        vq = FN[qn, V]
        out[14] = math.hypot(P[vq, 0] - x0, P[vq, 1] - y0) / L
        out[15] = 1.0 if FN[qn, LOOP] == FN[n, LOOP] else 0.0
        out[16] = PR[i, COL_K] / 4.0
        return
    proposal_quad(S, n, PR, i, q, nodes)
    out[8] = quad_rs(q)
    lo = 1e300
    hi = 0.0
    for k in range(4):
        k1 = (k + 1) % 4
        a = nodes[k]
        b = nodes[k1]
        if a >= 0 and b >= 0 and FN[a, NEXT] == b:
            continue
        r = math.hypot(q[k1, 0] - q[k, 0], q[k1, 1] - q[k, 1]) / ht
        lo = min(lo, r)
        hi = max(hi, r)
    out[9] = lo if hi > 0.0 else 1.0
    out[10] = hi if hi > 0.0 else 1.0
    # corners leaving the front: P0 for types 1 and 5, P0 and its neighbour for 2 and 3
    fin = (1, 2) if t == T_RIGHT or t == T_LEFT else ((1, -1) if t == T_ONE or t == T_SNAP
                                                      else (-1, -1))
    irregular = 0
    regular = 0
    res = math.pi
    for k in range(4):
        nk = nodes[k]
        if nk < 0:
            continue
        if k == fin[0] or k == fin[1]:
            vk = FN[nk, V]
            if VI[vk, BFLAG] == 0:
                if VI[vk, NQUAD] + 1 == 4:
                    regular += 1
                else:
                    irregular += 1
        else:
            res = min(res, FANG[nk] - corner_angle(q, k))
    out[11] = irregular
    out[12] = regular
    out[13] = res / math.pi
    if t == T_SNAP or t == T_BRIDGE:
        qn = int(PR[i, COL_NODE])
        vq = FN[qn, V]
        out[14] = math.hypot(P[vq, 0] - x0, P[vq, 1] - y0) / L
        out[15] = 1.0 if FN[qn, LOOP] == FN[n, LOOP] else 0.0
    if t == T_ONE:
        out[17] = math.hypot(q[3, 0] - x0, q[3, 1] - y0) / ht
    elif t == T_TWO:
        out[17] = 0.5 * (math.hypot(q[2, 0] - q[1, 0], q[2, 1] - q[1, 1])
                         + math.hypot(q[3, 0] - x0, q[3, 1] - y0)) / ht
    # room: the nearest other front node to the new vertices (or to the quad's centre)
    cx = 0.25 * (q[0, 0] + q[1, 0] + q[2, 0] + q[3, 0])
    cy = 0.25 * (q[0, 1] + q[1, 1] + q[2, 1] + q[3, 1])
    room = VIEW
    for j in range(nb):
        qn = buf[j]
        if qn == nodes[0] or qn == nodes[1] or qn == nodes[2] or qn == nodes[3]:
            continue
        if FN[qn, ALIVE] != 1:
            continue
        vq = FN[qn, V]
        for k in range(4):
            if nodes[k] < 0:
                room = min(room, math.hypot(P[vq, 0] - q[k, 0], P[vq, 1] - q[k, 1]) / ht)
        if nodes[0] >= 0 and nodes[1] >= 0 and nodes[2] >= 0 and nodes[3] >= 0:
            room = min(room, math.hypot(P[vq, 0] - cx, P[vq, 1] - cy) / ht)
    out[18] = room


# ---------------------------------------------------------------- the kernel


@njit(cache=True, fastmath=True)
def _step_part(W, x, h0, z):
    """h0 = A standardised(x) + b1 (the per-step half of the first layer); z is scratch."""
    A, b1, mu, sd = W[0], W[2], W[7], W[8]
    nin = A.shape[1]
    for k in range(nin):
        z[k] = (x[k] - mu[k]) / sd[k]
    for j in range(A.shape[0]):
        s = b1[j]
        for k in range(nin):
            s += A[j, k] * z[k]
        h0[j] = s


@njit(cache=True, fastmath=True)
def _logit(W, h0, c, h1, z):
    """The network's logit of the candidate features c, given the step's h0; z is scratch."""
    B, W2, b2, w3, b3, mu, sd = W[1], W[3], W[4], W[5], W[6], W[7], W[8]
    off = W[0].shape[1]
    nin = B.shape[1]
    for k in range(nin):
        z[k] = (c[k] - mu[off + k]) / sd[off + k]
    for j in range(B.shape[0]):
        s = h0[j]
        for k in range(nin):
            s += B[j, k] * z[k]
        h1[j] = s if s > 0.0 else 0.0
    out = b3[0]
    for j in range(W2.shape[0]):
        s = b2[j]
        for k in range(W2.shape[1]):
            s += W2[j, k] * h1[k]
        if s > 0.0:
            out += w3[j] * s
    return out


@njit(cache=True)
def _valid(S, n, PR, i, buf, relax, q, nodes):
    """Whether the guard accepts proposal row i (the log's label mask), as ``_select`` asks."""
    L = 0.5 * (edge_len(S, n) + edge_len(S, S.FN[n, PREV]))
    if int(PR[i, COL_TYPE]) == T_CONNECT:
        return guard_chain(S, n, int(PR[i, COL_NODE]), L, buf)
    proposal_quad(S, n, PR, i, q, nodes)
    return guard(S, q, nodes, L, buf, relax) >= 0.0


@njit(cache=True)
def offer(S, n, PR, buf, relax, X, logging):
    """The candidates of node n in ``PR[:m]`` (the rules' rows the step's threshold admits,
    in the rules' order), the state and context in ``X[0]`` and the candidates' features in
    ``X[4]``; returns (m, the rules' choice among them when ``logging``, else -1)."""
    x, C, q, nodes = X[0], X[4], X[9], X[10]
    m = rules_propose(S, n, PR, buf, relax)
    if m == 0:
        return 0, -1
    label = _select(S, n, PR, m, relax, buf, q, nodes) if logging else -1
    k = 0
    for i in range(m):
        if PR[i, COL_SCORE] >= THRESH[relax]:
            if k != i:
                PR[k, :] = PR[i, :]
            if i == label:
                label = k
            k += 1
        elif i == label:
            label = -1
    m = k
    if m == 0:
        return 0, -1
    FN, P = S.FN, S.P
    v0 = FN[n, V]
    ht = size_at(S, P[v0, 0], P[v0, 1])
    er = math.hypot(P[FN[FN[n, NEXT], V], 0] - P[v0, 0], P[FN[FN[n, NEXT], V], 1] - P[v0, 1])
    el = math.hypot(P[FN[FN[n, PREV], V], 0] - P[v0, 0], P[FN[FN[n, PREV], V], 1] - P[v0, 1])
    L = min(max(0.5 * (er + el), S.SGP[6] * ht), S.SGP[7] * ht)
    state_vector(S, n, x, buf)
    nb = context(S, n, relax, x[STATE_DIM:], buf)
    for i in range(m):
        candidate(S, n, PR, i, ht, L, q, nodes, C[i], buf, nb)
    return m, label


@njit(cache=True)
def log_step(S, n, PR, m, label, buf, relax, X):
    """Append the step (state, candidates, the guard's verdicts, ``label``) to X's log."""
    x, C, SL, SN, CL, q, nodes = X[0], X[4], X[6], X[7], X[8], X[9], X[10]
    if label < 0 or SN[0] >= SL.shape[0] or CL.shape[0] - SN[1] < m:
        return
    r = SN[0]
    SL[r, 0] = SN[1]
    SL[r, 1] = m
    SL[r, 2] = label
    SL[r, 3:] = x[:STEP_DIM]
    for i in range(m):   # the features, then whether the guard takes the candidate
        CL[SN[1] + i, :CAND_DIM] = C[i, :]
        CL[SN[1] + i, CAND_DIM] = 1.0 if _valid(S, n, PR, i, buf, relax, q, nodes) else 0.0
    SN[0] = r + 1
    SN[1] += m


@njit(cache=True)
def _explore(PR, m, margin):
    """A close call (the two best logits within ``margin``) is taken either way, by a coin
    (numba's generator, seeded by ``seed_search``): the search's perturbed episodes."""
    a = 0
    for i in range(1, m):
        if PR[i, PR_COLS - 1] > PR[a, PR_COLS - 1]:
            a = i
    b = -1
    for i in range(m):
        if i != a and (b < 0 or PR[i, PR_COLS - 1] > PR[b, PR_COLS - 1]):
            b = i
    if PR[a, PR_COLS - 1] - PR[b, PR_COLS - 1] < margin and np.random.random() < 0.5:
        z = PR[a, PR_COLS - 1]
        PR[a, PR_COLS - 1] = PR[b, PR_COLS - 1]
        PR[b, PR_COLS - 1] = z


@njit(cache=True)
def seed_search(seed):
    """Seed numba's generator for the search's coin flips (``_explore``)."""
    np.random.seed(seed)


@njit(cache=True)
def rank_propose(S, n, PR, buf, relax, W, X):
    """The candidates of node n, ordered by the network (``W[9][0]`` == 1: by the rules'
    score; ``W[9][1]`` > 0: close calls by a coin, ``_explore``); returns the count. With a
    log (``X[6]`` rows) the step is recorded."""
    h0, h1, C, z = X[1], X[2], X[4], X[5]
    logging = X[6].shape[0] > 0
    m, label = offer(S, n, PR, buf, relax, X, logging)
    if m == 0:
        return 0
    rules_order = W[9][0] == 1.0
    if not rules_order:
        _step_part(W, X[0], h0, z)
        for i in range(m):
            PR[i, PR_COLS - 1] = _logit(W, h0, C[i], h1, z)
        if W[9][1] > 0.0 and m > 1:
            _explore(PR, m, W[9][1])
    if logging:
        log_step(S, n, PR, m, label, buf, relax, X)
    if rules_order:
        return m
    # order by the network's logit; the score the engine reads is 1 + sigmoid(logit)
    for i in range(m):
        PR[i, COL_SCORE] = 1.0 + 1.0 / (1.0 + math.exp(-PR[i, PR_COLS - 1]))
        PR[i, COL_SRC] = SRC_NET
    sort_rows(PR, m)
    return m


@njit(cache=True, inline="always")
def propose(S, n, PR, buf, relax, W, X):
    """The ranking policy's propose kernel of the engine protocol."""
    return rank_propose(S, n, PR, buf, relax, W, X)


# ---------------------------------------------------------------- Python side


@dataclass
class Ranker:
    """The ranking network's arrays and header (``load_ranker``)."""

    layers: dict
    header: dict = field(default_factory=dict)

    margin: float = 0.0
    """> 0: close calls within this logit margin are taken either way by a coin (search)"""

    def arrays(self, rules_order: bool = False) -> tuple:
        L = self.layers
        return (L["A"], L["B"], L["b1"], L["W2"], L["b2"], L["w3"], L["b3"], L["mu"],
                L["sd"], np.array([1.0 if rules_order else 0.0, self.margin]))

    def logits(self, steps: np.ndarray, cands: np.ndarray) -> np.ndarray:
        """Numpy reference: logits of candidate rows ``cands`` (B, CAND_DIM) whose step rows
        are ``steps`` (B, STEP_DIM)."""
        L = self.layers
        xs = (steps - L["mu"][:STEP_DIM]) / L["sd"][:STEP_DIM]
        xc = (cands - L["mu"][STEP_DIM:]) / L["sd"][STEP_DIM:]
        h1 = np.maximum(xs @ L["A"].T + xc @ L["B"].T + L["b1"], 0.0)
        h2 = np.maximum(h1 @ L["W2"].T + L["b2"], 0.0)
        return h2 @ L["w3"] + L["b3"][0]


LAYER_KEYS = ("A", "B", "b1", "W2", "b2", "w3", "b3", "mu", "sd")


def default_path() -> Path:
    return WEIGHTS_DIR / "net.npz"


def save_ranker(path: str | Path, layers: dict, training: dict | None = None,
                metrics: dict | None = None) -> Path:
    """Write the ranker's arrays (``LAYER_KEYS``) as a versioned ``.npz`` with a JSON header."""
    header = {"schema": RANK_SCHEMA, "version": RANK_VERSION, "feature_schema": FEATURE_SCHEMA,
              "state_dim": STEP_DIM, "candidate_dim": CAND_DIM,
              "width": int(layers["A"].shape[0]), "training": training or {},
              "metrics": metrics or {}}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, header=np.str_(json.dumps(header)),
                        **{k: np.asarray(layers[k], np.float64) for k in LAYER_KEYS})
    return path


def load_ranker(path: str | Path | None = None) -> Ranker:
    """Load and check a ranker file (default: the shipped ``weights/net.npz``); a missing,
    unreadable or stale file raises WeightsError with one clear line."""
    path = Path(path) if path is not None else default_path()
    if not path.is_file():
        raise WeightsError(f"ranker weights {path} not found (train them with "
                           "`quadfront train net`)")
    try:
        with np.load(path, allow_pickle=False) as z:
            header: dict[str, Any] = json.loads(str(z["header"]))
            layers = {k: np.ascontiguousarray(z[k], np.float64) for k in LAYER_KEYS}
    except Exception as exc:  # zip, JSON or key errors: one clear line
        raise WeightsError(f"ranker weights {path} are unreadable: {exc}") from exc
    got = (header.get("schema"), header.get("version"), header.get("feature_schema"),
           header.get("state_dim"), header.get("candidate_dim"))
    want = (RANK_SCHEMA, RANK_VERSION, FEATURE_SCHEMA, STEP_DIM, CAND_DIM)
    if got != want:
        raise WeightsError(f"ranker weights {path} are {got}; this quadfront needs {want}: "
                           "retrain with `quadfront train net`")
    H = layers["A"].shape[0]
    shapes = {"A": (H, STEP_DIM), "B": (H, CAND_DIM), "b1": (H,), "W2": (H, H), "b2": (H,),
              "w3": (H,), "b3": (1,), "mu": (STEP_DIM + CAND_DIM,),
              "sd": (STEP_DIM + CAND_DIM,)}
    if any(layers[k].shape != s for k, s in shapes.items()):
        raise WeightsError(f"ranker weights {path}: the arrays do not fit the header")
    return Ranker(layers, header)


class RankRecording:
    """Record the ranking policy's steps: pass as ``mesh(policy="net", weights=...)``.

    ``ranker`` is a ``Ranker`` or a path (None: the shipped file); ``teacher=True`` orders
    by the rules' score (the rules' meshes). Every engine run of the call (regions, the loops
    the front leaves, the repatches) logs into one store, sized by the first run; ``steps()``
    gives (step rows (n, 3 + STEP_DIM): first candidate row, count, label, inputs; candidate
    rows (features, then 1 where the guard accepts the candidate))."""

    def __init__(self, ranker=None, teacher: bool = False):
        self.ranker = ranker
        self.teacher = teacher
        self.store: tuple | None = None

    def steps(self) -> tuple[np.ndarray, np.ndarray]:
        if self.store is None:
            return np.zeros((0, 3 + STEP_DIM)), np.zeros((0, CAND_DIM + 1))
        SL, SN, CL = self.store
        return SL[:int(SN[0])].copy(), CL[:int(SN[1])].copy()


def scratch(W: tuple, max_steps: int, log: RankRecording | None = None) -> tuple:
    """The kernel's work arrays: state + context, three hidden vectors, candidate features,
    standardised inputs, the step and candidate logs (``log``'s store; empty without one), a (4, 2)
    quad and its 4 nodes."""
    H = W[0].shape[0]
    if log is not None:
        if log.store is None:
            steps = 4 * max_steps + 20_000
            log.store = (np.zeros((steps, 3 + STEP_DIM)), np.zeros(2, np.int64),
                         np.zeros((10 * steps, CAND_DIM + 1)))
        SL, SN, CL = log.store
    else:
        SL, SN, CL = np.zeros((0, 3 + STEP_DIM)), np.zeros(2, np.int64), np.zeros((0, CAND_DIM + 1))
    return (np.zeros(STEP_DIM), np.zeros(H), np.zeros(H), np.zeros(H),
            np.zeros((64, CAND_DIM)), np.zeros(STEP_DIM + CAND_DIM), SL, SN, CL,
            np.zeros((4, 2)), np.zeros(4, np.int64))


_SHIPPED: dict[str, Ranker] = {}


def _ranker(spec) -> Ranker:
    if isinstance(spec, Ranker):
        return spec
    if spec is None:
        if "net" not in _SHIPPED:
            _SHIPPED["net"] = load_ranker()
        return _SHIPPED["net"]
    return load_ranker(spec)


def _untrained() -> Ranker:
    """A ranker of zeros (the teacher mode reads no weights)."""
    H = 1
    z = {"A": np.zeros((H, STEP_DIM)), "B": np.zeros((H, CAND_DIM)), "b1": np.zeros(H),
         "W2": np.zeros((H, H)), "b2": np.zeros(H), "w3": np.zeros(H), "b3": np.zeros(1),
         "mu": np.zeros(STEP_DIM + CAND_DIM), "sd": np.ones(STEP_DIM + CAND_DIM)}
    return Ranker(z)


def bind(kernel: int, weights=None) -> Bound:
    """``weights``: a ranker path or ``Ranker`` (None: the shipped file), or a
    ``RankRecording``."""
    log = weights if isinstance(weights, RankRecording) else None
    if log is not None:
        rk = _untrained() if log.teacher and log.ranker is None else _ranker(log.ranker)
        W = rk.arrays(rules_order=log.teacher)
    else:
        W = _ranker(weights).arrays()
    return Bound(kernel, W, lambda W, max_steps: scratch(W, max_steps, log))


register("net", propose, bind=bind, repatch=True,
         doc="the rules' candidates of every update type, ordered by a ranking network "
             "(policy/weights/net.npz)")
