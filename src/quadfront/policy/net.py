"""Inference of the learned policies without torch: versioned ``.npz`` weights, numpy and numba.

A weights file holds four residual MLPs (``pi_a`` .. ``pi_d``, see
``learn/nets.py``) as flat arrays, numba-friendly:

* ``{k}_params`` float64 (P,): every layer's W (out, in) row-major, then b (out,);
* ``{k}_table`` int64 (L, 3): per layer (offset into params, out, in), in
  forward order: input layer, two per residual block, head;

and ``header``, a JSON string: ``schema``, ``version``, ``state_schema``,
``state_dim``, ``nets`` (width, blocks, out_dim per net), ``training`` (data
and run summary) and ``metrics`` (held-out). Forward pass (input
standardisation folded into layer 0):

    h = relu(W0 x + b0);  h = relu(h + W2 relu(W1 h + b1) + b2) per block;  y = Wh h + bh

``mlp_forward`` is the numba kernel the engine calls per candidate;
``forward_numpy`` is its plain-numpy reference (also batched).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ..errors import WeightsError
from .state import STATE_DIM, STATE_SCHEMA

WEIGHTS_SCHEMA = "quadfront-policy-weights"
WEIGHTS_VERSION = 1
NET_NAMES = ("a", "b", "c", "d")
OUT_DIM = {"a": 2, "b": 4, "c": 2, "d": 4}
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"


# ---------------------------------------------------------------- numba kernels


@njit(cache=True, fastmath=True)
def _layer(params, table, layer):
    """(W (out, in), b (out,)) of layer ``layer`` as views into the flat params."""
    o = table[layer, 0]
    m = table[layer, 1]
    k = table[layer, 2]
    return params[o:o + m * k].reshape((m, k)), params[o + m * k:o + m * k + m]


@njit(cache=True, fastmath=True)
def _dense(W, b, x, y):
    """y = W x + b (no activation)."""
    m, k = W.shape
    for i in range(m):
        s = b[i]
        for j in range(k):
            s += W[i, j] * x[j]
        y[i] = s


@njit(cache=True, fastmath=True)
def mlp_forward(x, params, table, out, h, u):
    """Forward pass of one residual MLP on one state ``x``; writes ``out`` (out_dim,).

    ``h`` and ``u`` are scratch vectors of at least the network width (no
    allocation here: the engine reuses them). ``fastmath`` lets the dot products
    vectorise (reassociated sums: equal to numpy to ~1e-12, not bitwise).
    """
    nl = table.shape[0]
    w = table[0, 1]
    W, b = _layer(params, table, 0)
    _dense(W, b, x, h)
    for i in range(w):
        if h[i] < 0.0:
            h[i] = 0.0
    layer = 1
    while layer < nl - 1:
        W, b = _layer(params, table, layer)
        _dense(W, b, h, u)
        for i in range(w):
            if u[i] < 0.0:
                u[i] = 0.0
        W, b = _layer(params, table, layer + 1)
        for i in range(w):
            s = b[i]
            for j in range(w):
                s += W[i, j] * u[j]
            v = h[i] + s
            h[i] = v if v > 0.0 else 0.0
        layer += 2
    W, b = _layer(params, table, nl - 1)
    _dense(W, b, h, out)


@njit(cache=True)
def softmax_inplace(z):
    """Softmax of logits ``z`` in place (for pi_a / pi_b outputs)."""
    m = z[0]
    for i in range(1, z.shape[0]):
        if z[i] > m:
            m = z[i]
    s = 0.0
    for i in range(z.shape[0]):
        z[i] = np.exp(z[i] - m)
        s += z[i]
    for i in range(z.shape[0]):
        z[i] /= s


# ---------------------------------------------------------------- numpy reference


def forward_numpy(x: np.ndarray, params: np.ndarray, table: np.ndarray) -> np.ndarray:
    """The same forward pass in plain numpy; ``x`` (D,) or (B, D) -> (out,) or (B, out)."""
    x = np.asarray(x, np.float64)
    single = x.ndim == 1
    h = x[None] if single else x

    def layer(i):
        o, m, k = (int(v) for v in table[i])
        return params[o:o + m * k].reshape(m, k), params[o + m * k:o + m * k + m]

    w, b = layer(0)
    h = np.maximum(h @ w.T + b, 0.0)
    i = 1
    while i < len(table) - 1:
        w1, b1 = layer(i)
        w2, b2 = layer(i + 1)
        h = np.maximum(h + np.maximum(h @ w1.T + b1, 0.0) @ w2.T + b2, 0.0)
        i += 2
    w, b = layer(len(table) - 1)
    y = h @ w.T + b
    return y[0] if single else y


def pack_layers(layers: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Flatten [(W (out, in), b (out,)), ...] into (params float64, table int64 (L, 3))."""
    chunks, table, off = [], [], 0
    for w, b in layers:
        w = np.asarray(w, np.float64)
        b = np.asarray(b, np.float64)
        if w.ndim != 2 or b.shape != (w.shape[0],):
            raise ValueError(f"layer shapes {w.shape}, {b.shape} do not fit")
        table.append((off, w.shape[0], w.shape[1]))
        chunks += [w.ravel(), b]
        off += w.size + b.size
    return np.concatenate(chunks), np.array(table, np.int64)


# ---------------------------------------------------------------- the weights file


@dataclass
class PolicyWeights:
    """The four networks of a learned policy, as flat arrays for ``mlp_forward``."""

    params: dict[str, np.ndarray]
    table: dict[str, np.ndarray]
    header: dict = field(default_factory=dict)

    @property
    def width(self) -> int:
        """Largest layer width (size of the scratch vectors of ``mlp_forward``)."""
        return int(max(t[:, 1].max() for t in self.table.values()))

    def arrays(self, noise: tuple[float, ...] | None = None) -> tuple[np.ndarray, ...]:
        """The engine's weight tuple: (params_a, table_a, .., params_d, table_d, noise).

        ``noise`` is (eta, alpha, sigma2) of the RL exploration (paper eqs. 9-10):
        pi_a / pi_b probabilities become eta p + (1 - eta) Dir(alpha) and the action is
        sampled from them; pi_c / pi_d outputs get N(0, sigma2 I). A fourth entry > 0 takes
        the most probable action of the noisy probabilities instead of sampling it. None:
        deterministic (most probable first, no noise), as ``quadfront mesh`` runs.
        """
        out: list[np.ndarray] = []
        for k in NET_NAMES:
            out += [self.params[k], self.table[k]]
        out.append(np.array(noise if noise is not None else (1.0, 0.0, 0.0), np.float64))
        return tuple(out)

    def layers(self) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
        """Per network, [(W (out, in), b (out,)), ...] in forward order (inverse of
        ``pack_layers``; what ``save_weights`` takes)."""
        return {k: [(self.params[k][o:o + m * n].reshape(m, n).copy(),
                     self.params[k][o + m * n:o + m * n + m].copy()) for o, m, n in self.table[k]]
                for k in NET_NAMES}

    def predict(self, name: str, x: np.ndarray) -> np.ndarray:
        """Raw outputs of network ``name`` (a/b: logits; c/d: polar coordinates) for states x."""
        return forward_numpy(x, self.params[name], self.table[name])


def save_weights(path: str | Path, layers: dict[str, list[tuple[np.ndarray, np.ndarray]]],
                 training: dict | None = None, metrics: dict | None = None,
                 policy: str = "sl") -> Path:
    """Write the four networks' layers (numpy arrays) as a versioned weights ``.npz``."""
    arrays: dict[str, np.ndarray] = {}
    nets = {}
    for k in NET_NAMES:
        params, table = pack_layers(layers[k])
        arrays[f"{k}_params"] = params
        arrays[f"{k}_table"] = table
        nets[k] = {"width": int(table[0, 1]), "blocks": (len(table) - 2) // 2,
                   "out_dim": int(table[-1, 1]), "in_dim": int(table[0, 2])}
    header = {"schema": WEIGHTS_SCHEMA, "version": WEIGHTS_VERSION, "policy": policy,
              "state_schema": STATE_SCHEMA, "state_dim": STATE_DIM, "nets": nets,
              "training": training or {}, "metrics": metrics or {}}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, header=np.str_(json.dumps(header)), **arrays)
    return path


def default_path(policy: str = "sl") -> Path:
    return WEIGHTS_DIR / f"{policy}.npz"


def load_weights(path: str | Path | None = None, policy: str = "sl") -> PolicyWeights:
    """Load and check a weights file (default: the shipped ``weights/{policy}.npz``).

    Raises WeightsError when the file is missing or unreadable, or when its
    schema, version or state layout is not the one this quadfront computes.
    """
    path = Path(path) if path is not None else default_path(policy)
    if not path.is_file():
        raise WeightsError(f"weights file {path} not found (train it with "
                           f"`quadfront train {policy if policy in ('sl', 'rl') else 'sl'}`)")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except Exception as exc:  # zipfile / format errors: one clear line
        raise WeightsError(f"weights file {path} is unreadable: {exc}") from exc
    if "header" not in data:
        raise WeightsError(f"weights file {path} has no header: not a quadfront weights file")
    try:
        header: dict[str, Any] = json.loads(str(data["header"]))
    except (ValueError, TypeError) as exc:
        raise WeightsError(f"weights file {path}: header is not JSON ({exc})") from exc
    got = (header.get("schema"), header.get("version"), header.get("state_schema"),
           header.get("state_dim"))
    want = (WEIGHTS_SCHEMA, WEIGHTS_VERSION, STATE_SCHEMA, STATE_DIM)
    if got != want:
        raise WeightsError(
            f"weights file {path} is of schema {got[0]!r} v{got[1]} for state schema {got[2]} "
            f"({got[3]} inputs); this quadfront needs {want[0]!r} v{want[1]} for state schema "
            f"{want[2]} ({want[3]} inputs): retrain with `quadfront train sl` or reinstall")
    params, table = {}, {}
    for k in NET_NAMES:
        try:
            p = np.ascontiguousarray(data[f"{k}_params"], np.float64)
            t = np.ascontiguousarray(data[f"{k}_table"], np.int64)
        except KeyError as exc:
            raise WeightsError(f"weights file {path} misses network pi_{k}") from exc
        _check_table(path, k, p, t)
        params[k], table[k] = p, t
    return PolicyWeights(params=params, table=table, header=header)


def _check_table(path: Path, k: str, p: np.ndarray, t: np.ndarray) -> None:
    bad = None
    if t.ndim != 2 or t.shape[1] != 3 or len(t) < 2 or (len(t) - 2) % 2:
        bad = f"layer table of shape {t.shape}"
    elif t[0, 2] != STATE_DIM or t[-1, 1] != OUT_DIM[k]:
        bad = f"{t[0, 2]} inputs / {t[-1, 1]} outputs (want {STATE_DIM} / {OUT_DIM[k]})"
    else:
        off = 0
        w = t[0, 1]
        for i, (o, m, n) in enumerate(t.tolist()):
            if o != off or (0 < i < len(t) - 1 and (m != w or n != w)) or (i == len(t) - 1 and n != w):
                bad = f"layer {i} ({o}, {m}, {n}) does not chain"
                break
            off += m * n + m
        if bad is None and off != len(p):
            bad = f"{len(p)} parameters for a table of {off}"
    if bad:
        raise WeightsError(f"weights file {path}: network pi_{k} is malformed: {bad}")
