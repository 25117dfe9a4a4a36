"""The learned clean-up's scorer: one residual MLP on an edit's features, versioned ``.npz``.

The file holds ``params`` / ``table`` (the layout of ``net.pack_layers``: every layer's W then
b, forward order) and ``header``, a JSON string: ``schema``, ``version``, ``feature_schema``,
``feature_dim``, ``net`` (width, blocks), ``training`` (the command, seed and data that made
it) and ``metrics``. The forward pass is ``net.forward_numpy``'s (numpy, batched; no torch);
its output is the logit that the edit starts a chain of edits ending in a lower energy.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import WeightsError
from .net import WEIGHTS_DIR, pack_layers

__all__ = ["CLEANUP_SCHEMA", "CleanupScorer", "default_path", "load_scorer", "save_scorer"]

CLEANUP_SCHEMA = "quadfront-cleanup-weights"
CLEANUP_VERSION = 1


@dataclass
class CleanupScorer:
    """The scorer's flat arrays and header; ``logits(x)`` on a batch of feature rows."""

    params: np.ndarray
    table: np.ndarray
    header: dict = field(default_factory=dict)

    def logits(self, x: np.ndarray) -> np.ndarray:
        """(B,) logits for the feature rows ``x`` (B, feature_dim): ``net.forward_numpy``'s
        operations on the same views of ``params``, the layers sliced once."""
        layers = self.__dict__.get("_layers")
        if layers is None:
            layers = self.__dict__["_layers"] = _layers(self.params, self.table)
        h = np.atleast_2d(np.asarray(x, np.float64))
        w, b = layers[0]
        h = np.maximum(h @ w.T + b, 0.0)
        for i in range(1, len(layers) - 1, 2):
            w1, b1 = layers[i]
            w2, b2 = layers[i + 1]
            h = np.maximum(h + np.maximum(h @ w1.T + b1, 0.0) @ w2.T + b2, 0.0)
        w, b = layers[-1]
        return (h @ w.T + b)[:, 0]


def _layers(params: np.ndarray, table: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(W, b), ...] as ``net.forward_numpy`` slices them."""
    out = []
    for o, m, k in (tuple(int(v) for v in row) for row in table):
        out.append((params[o:o + m * k].reshape(m, k), params[o + m * k:o + m * k + m]))
    return out


def default_path() -> Path:
    return WEIGHTS_DIR / "cleanup.npz"


def save_scorer(path: str | Path, layers: list[tuple[np.ndarray, np.ndarray]],
                feature_schema: int, training: dict | None = None,
                metrics: dict | None = None) -> Path:
    """Write the scorer's layers [(W (out, in), b (out,)), ...] as a versioned ``.npz``."""
    params, table = pack_layers(layers)
    header = {"schema": CLEANUP_SCHEMA, "version": CLEANUP_VERSION,
              "feature_schema": feature_schema, "feature_dim": int(table[0, 2]),
              "net": {"width": int(table[0, 1]), "blocks": (len(table) - 2) // 2},
              "training": training or {}, "metrics": metrics or {}}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, header=np.str_(json.dumps(header)), params=params, table=table)
    return path


def load_scorer(path: str | Path | None, feature_schema: int, feature_dim: int
                ) -> CleanupScorer:
    """Load and check a scorer file (default: the shipped ``weights/cleanup.npz``); a missing,
    unreadable or stale file raises WeightsError with one clear line."""
    path = Path(path) if path is not None else default_path()
    if not path.is_file():
        raise WeightsError(f"clean-up weights {path} not found (train them with "
                           "`quadfront train cleanup`)")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        header: dict[str, Any] = json.loads(str(data["header"]))
        params = np.ascontiguousarray(data["params"], np.float64)
        table = np.ascontiguousarray(data["table"], np.int64)
    except Exception as exc:  # zip, JSON or key errors: one clear line
        raise WeightsError(f"clean-up weights {path} are unreadable: {exc}") from exc
    got = (header.get("schema"), header.get("version"), header.get("feature_schema"),
           header.get("feature_dim"))
    want = (CLEANUP_SCHEMA, CLEANUP_VERSION, feature_schema, feature_dim)
    if got != want:
        raise WeightsError(f"clean-up weights {path} are of schema {got[0]!r} v{got[1]}, "
                           f"features v{got[2]} ({got[3]} inputs); this quadfront needs "
                           f"{want[0]!r} v{want[1]}, features v{want[2]} ({want[3]} inputs): "
                           "retrain with `quadfront train cleanup`")
    ok = table.ndim == 2 and table.shape[1] == 3 and len(table) >= 2
    if ok:
        off = 0
        for o, m, k in table.tolist():
            ok = ok and o == off
            off += m * k + m
        ok = ok and off == len(params) and table[0, 2] == feature_dim and table[-1, 1] == 1
    if not ok:
        raise WeightsError(f"clean-up weights {path}: the layer table does not fit the "
                           "parameters")
    return CleanupScorer(params, table, header)
