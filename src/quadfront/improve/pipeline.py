"""The post-processing of ``mesh()``, in order, with its thresholds.

After the engine and the closures have meshed every region, ``run`` applies:

1. ``smooth_and_repatch``: quality-guarded smoothing, then up to ``REPATCH_PASSES`` passes
   of re-meshing the patches around the quads whose scaled Jacobian is below
   ``SJ_REPATCH`` (``repatch.improve_worst``), each followed by smoothing again;
2. ``clean_up`` (``CLEANUPS``): the topological clean-up of extraordinary points, greedy
   (``cleanup.reduce_eps``) or learned (``learned_cleanup.reduce_eps_learned``), or none;
3. ``optimize_worst_quads``: max-min vertex moves around the quads still below ``SJ_RAISE``;
4. ``raise_squareness``: the same on squareness R^s (paper eq. 11) below ``RS_RAISE``;
5. ``repatch_squareness``: the patches of the quads still below ``RS_REPATCH`` re-advanced,
   kept when their worst R^s is better, then step 4 again.

The seeds (the first points) never move; the patches are re-advanced in the engine's
normalised coordinates. Each step that changes the mesh counts itself in ``fallbacks``
(``quality_repatch``, ``worst_optimized``, ``squareness_repatch``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import OptionError
from ..optimize import optimize_worst
from ..smoothing import smooth
from .cleanup import reduce_eps
from .repatch import improve_worst

__all__ = ["CLEANUPS", "DEFAULT_CLEANUP", "LAYERS_CLEANUP", "PipelineMesh", "cleanup_kind", "compact", "run"]

CLEANUPS = ("greedy", "learned", "none")
"""The clean-ups ``mesh(cleanup=...)`` and ``--cleanup`` take."""

DEFAULT_CLEANUP = "learned"
"""The clean-up of ``cleanup=True`` and of the command line's default."""

LAYERS_CLEANUP = "greedy"
"""The default clean-up of a mesh with boundary layers: the learned pass moves EPs onto the
boundary, where the layer templates can cut a sliver (docs/learning.md)."""

REPATCH_PASSES = 3
"""Rounds of (re-mesh the worst quads' patches, smooth again) after the first smoothing."""

SJ_REPATCH = 0.3
"""Quads of scaled Jacobian below this get their patch re-meshed (``improve_worst``)."""

SJ_RAISE = 0.4
"""Quads of scaled Jacobian below this get a max-min pass (``optimize_worst``)."""

RS_RAISE = 0.4
"""Quads of squareness R^s below this get a last max-min pass on R^s (``optimize_worst``)."""

RS_RAISE_SWEEPS = 10
"""Gauss-Seidel sweeps of that pass (two vertex rings around each quad)."""

RS_REPATCH = 0.3
"""Quads still below this squareness after that pass get their patch re-advanced
(``improve_worst(key="rs")``)."""


@dataclass
class PipelineMesh:
    """The mesh being post-processed: points in domain coordinates, the seeds first."""

    points: np.ndarray
    quads: np.ndarray
    region: np.ndarray
    parent_edge: dict          # split boundary edge -> its seed edge
    seeds: np.ndarray          # (k, 2): the first k points, which never move
    center: np.ndarray         # the engine frame: normalised = (x - center) / scale
    scale: float
    fallbacks: dict
    policy: Any                # bound policy of the re-meshed patches (``improve_worst``)
    cleanup_edits: dict = field(default_factory=dict)
    rs_raised: int = 0

    def fixed(self) -> np.ndarray:
        """(n,) mask of the seeds."""
        mask = np.zeros(len(self.points), bool)
        mask[:len(self.seeds)] = True
        return mask

    def pin_seeds(self) -> None:
        self.points[:len(self.seeds)] = self.seeds

    def normalised(self) -> np.ndarray:
        return (self.points - self.center) / self.scale

    def add_points(self, normalised: np.ndarray) -> None:
        """Append the points of ``normalised`` beyond the current ones, in domain coordinates."""
        self.points = np.vstack([self.points,
                                 normalised[len(self.points):] * self.scale + self.center])

    def compact(self) -> None:
        self.points, self.quads, self.parent_edge = compact(self.points, self.quads,
                                                            len(self.seeds), self.parent_edge)


def cleanup_kind(cleanup: bool | str, layers: bool = False) -> str:
    """The clean-up named by ``cleanup``: one of ``CLEANUPS``, True (``DEFAULT_CLEANUP``, or
    ``LAYERS_CLEANUP`` when the mesh gets boundary ``layers``) or False ("none")."""
    if cleanup is True:
        return LAYERS_CLEANUP if layers else DEFAULT_CLEANUP
    if cleanup is False or cleanup is None:
        return "none"
    if isinstance(cleanup, str) and cleanup in CLEANUPS:
        return cleanup
    raise OptionError(f"cleanup must be one of {', '.join(CLEANUPS)} (or True / False), "
                      f"got {cleanup!r}")


def run(m: PipelineMesh, *, cleanup: bool | str = True) -> PipelineMesh:
    """mesh()'s post-processing of ``m`` (changed in place), in order."""
    kind = cleanup_kind(cleanup)
    smooth_and_repatch(m)
    if kind != "none":
        clean_up(m, kind)
    optimize_worst_quads(m)
    m.rs_raised = raise_squareness(m)
    repatch_squareness(m)
    return m


def smooth_and_repatch(m: PipelineMesh) -> None:
    """Smooth; then re-mesh the worst quads' patches and smooth again, while any is replaced."""
    m.points = smooth(m.points, m.quads, m.fixed())
    m.pin_seeds()
    patched = 0
    for _pass in range(REPATCH_PASSES):
        pn, m.quads, m.region, done = improve_worst(m.normalised(), m.quads, m.region, m.fixed(),
                                                    m.policy, threshold=SJ_REPATCH)
        if not done:
            break
        patched += done
        m.add_points(pn)
        m.points = smooth(m.points, m.quads, m.fixed())
        m.pin_seeds()
    if patched:
        m.fallbacks["quality_repatch"] = patched
        m.compact()


def clean_up(m: PipelineMesh, kind: str = "greedy") -> None:
    """Fewer extraordinary points where fronts met: ``kind`` "greedy" (diagonal collapses,
    edge flips) or "learned" (chains of those and vertex splits, searched with the shipped
    scorer)."""
    if kind == "learned":
        from .learned_cleanup import reduce_eps_learned, shipped_scorer

        m.points, m.quads, m.region, m.cleanup_edits = reduce_eps_learned(
            m.points, m.quads, m.region, m.fixed(), scorer=shipped_scorer())
    else:
        m.points, m.quads, m.region, m.cleanup_edits = reduce_eps(m.points, m.quads, m.region,
                                                                  m.fixed())
    m.compact()


def optimize_worst_quads(m: PipelineMesh) -> None:
    """Max-min moves of the vertices around the quads still below ``SJ_RAISE``."""
    m.points, raised = optimize_worst(m.points, m.quads, m.fixed(), threshold=SJ_RAISE)
    if raised:
        m.fallbacks["worst_optimized"] = raised


def raise_squareness(m: PipelineMesh) -> int:
    """Max-min moves on R^s around the least square quads (short edges, sharp or flat
    corners); returns how many rose above ``RS_RAISE``."""
    m.points, raised = optimize_worst(m.points, m.quads, m.fixed(), key="rs", threshold=RS_RAISE,
                                      rings=2, sweeps=RS_RAISE_SWEEPS)
    m.pin_seeds()
    return raised


def repatch_squareness(m: PipelineMesh) -> None:
    """The quads still far from square (a flat strip where a coarse edge meets fine quads):
    their patch re-advanced, kept when its worst R^s is better, then R^s raised again."""
    pn, m.quads, m.region, squared = improve_worst(m.normalised(), m.quads, m.region, m.fixed(),
                                                   m.policy, threshold=RS_REPATCH, key="rs")
    if squared:
        m.fallbacks["squareness_repatch"] = squared
        m.add_points(pn)
        m.compact()
        raise_squareness(m)


def compact(points, quads, n_fixed, parent_edge):
    """Drop interior points no quad uses (the boundary seeds keep their ids); returns the
    points, the quads and ``parent_edge`` (split boundary edge -> its seed edge) renumbered."""
    used = np.zeros(len(points), bool)
    used[quads.ravel()] = True
    used[:n_fixed] = True
    if used.all():
        return points, quads, parent_edge
    new_id = np.cumsum(used) - 1
    parent_edge = {(int(min(new_id[a], new_id[b])), int(max(new_id[a], new_id[b]))): v
                   for (a, b), v in parent_edge.items()}
    return points[used], new_id[quads], parent_edge
