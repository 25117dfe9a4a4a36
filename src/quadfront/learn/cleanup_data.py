"""Front meshes for the learned clean-up: ``mesh()``'s state just before the clean-up.

A *front mesh* is what ``improve.pipeline.run`` hands to the clean-up: the advancing front's
quads after smoothing and the repatches, with the seeds first. ``capture`` meshes a domain
and keeps that state (the clean-up and the rest of the pipeline run as usual);
``finish`` runs a clean-up on a captured state and then the rest of the pipeline, so the
greedy and the learned clean-up are compared on the very same front meshes. Both are plain
arrays (``FrontMesh``), saved as ``.npz`` without pickles.
"""
from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FrontMesh", "capture", "finish", "load_fronts", "save_fronts"]


@dataclass
class FrontMesh:
    """The pipeline state before the clean-up (``improve.pipeline.PipelineMesh``'s arrays)."""

    name: str
    points: np.ndarray
    quads: np.ndarray
    region: np.ndarray
    n_seeds: int
    center: np.ndarray
    scale: float
    parent_edge: np.ndarray  # (k, 4): split boundary edge (a, b) -> its seed edge (c, d)

    def pipeline_mesh(self):
        from ..meshing import policy_weights
        from ..improve.pipeline import PipelineMesh
        from ..policy import REPATCH_POLICY

        pe = {(int(a), int(b)): (int(c), int(d)) for a, b, c, d in self.parent_edge}
        return PipelineMesh(self.points.copy(), self.quads.copy(), self.region.copy(), pe,
                            self.points[:self.n_seeds].copy(), self.center.copy(), self.scale,
                            {}, policy_weights(REPATCH_POLICY))


@contextmanager
def _capturing(out: list):
    from ..improve import pipeline

    original = pipeline.clean_up

    def grab(m, *args: Any, **kw: Any):
        pe = np.array([[a, b, c, d] for (a, b), (c, d) in m.parent_edge.items()],
                      np.int64).reshape(-1, 4)
        out.append(FrontMesh("", m.points.copy(), m.quads.copy(), m.region.copy(),
                             len(m.seeds), np.asarray(m.center, float).copy(), float(m.scale),
                             pe))
        return original(m, *args, **kw)

    pipeline.clean_up = grab
    try:
        yield out
    finally:
        pipeline.clean_up = original


def capture(domain: Any, size: float, name: str = "", policy: str = "rules") -> FrontMesh | None:
    """The front mesh ``mesh(domain, size)`` hands to its clean-up (None: no clean-up ran)."""
    from ..meshing import mesh

    got: list[FrontMesh] = []
    with _capturing(got):
        mesh(domain, size, policy=policy, validate=False, cleanup="greedy")
    if not got:
        return None
    got[0].name = name
    return got[0]


def finish(front: FrontMesh, cleanup: str = "greedy") -> tuple[np.ndarray, np.ndarray, dict]:
    """(points, quads, cleanup edits) of ``front`` cleaned up by ``cleanup`` and post-processed
    as ``mesh()`` does."""
    from ..improve import pipeline

    m = front.pipeline_mesh()
    if cleanup != "none":
        pipeline.clean_up(m, cleanup)
    pipeline.optimize_worst_quads(m)
    m.rs_raised = pipeline.raise_squareness(m)
    pipeline.repatch_squareness(m)
    return m.points, m.quads, m.cleanup_edits


def save_fronts(path: str | Path, fronts: list[FrontMesh]) -> None:
    arrays: dict[str, np.ndarray] = {"names": np.array([f.name for f in fronts])}
    for i, f in enumerate(fronts):
        for key in ("points", "quads", "region", "center", "parent_edge"):
            arrays[f"{i}_{key}"] = np.asarray(getattr(f, key))
        arrays[f"{i}_meta"] = np.array([f.n_seeds, f.scale])
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)


def load_fronts(path: str | Path) -> list[FrontMesh]:
    with np.load(path, allow_pickle=False) as z:
        names = [str(s) for s in z["names"]]
        out = []
        for i, name in enumerate(names):
            meta = z[f"{i}_meta"]
            out.append(FrontMesh(name, z[f"{i}_points"], z[f"{i}_quads"], z[f"{i}_region"],
                                 int(meta[0]), z[f"{i}_center"], float(meta[1]),
                                 z[f"{i}_parent_edge"]))
    return out
