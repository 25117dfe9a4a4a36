"""Topological clean-up: fewer extraordinary points (EPs) and close EP pairs (cEPs).

An advancing front leaves its EPs where fronts meet and loops close, often side by side
(a valence-3 vertex next to a valence-5 one, two 3s on one quad). The paper's score
``R^ep = (1 - N_ep / N) (1 - N_cep / N)`` (eq. 12) punishes both. This pass edits the
connectivity locally, the way classical quad clean-up does (Canann et al. 1998; Verma and
Tautges 2016), with the edits of ``edits`` (diagonal collapses and edge flips), and keeps
an edit only when it lowers ``N_ep + N_cep`` over the vertices it touches (or keeps it and
lowers the sum of (valence - 4)^2) *and* the quads it makes are good (``Editor.commit``).
Around each EP, the candidate edits are tried greedily in order of the EPs they leave
(counted from the valences alone), so a collapse that removes four EPs goes before one that
moves them; when none helps, an edit that keeps the EP count (moving an EP, say) is tried
with each edit around the vertices it changed that then lowers the count, and both are kept
only together (two-step moves bring EPs two edges apart together). A collapse removes a 3-3
pair on a diagonal, and a 3-x-3-y quad of two 5s entirely.

(A doublet, an interior vertex of two quads, cannot occur: one of its two angles is at least
180 degrees, and every quad here is strictly convex.) Only the quads within a few vertex
rings of an EP are edited (``CleanupRegion``); the vertices on the cut around them keep
their valence. Only interior vertices that are not ``fixed`` are merged or moved; edges
between two regions or two fixed vertices are never flipped, so the boundary and shared
curves keep their seeds exactly. Each edit replaces a disc of convex quads by a disc of
convex quads with the same outline, so validity is kept. ``learned_cleanup`` is the
learned alternative on the same edits.
"""

from __future__ import annotations

import numpy as np

from ..topology import boundary_vertex_mask
from .edits import EditMesh, Editor, visit_eps

__all__ = ["CleanupRegion", "reduce_eps"]

_RINGS = 5  # vertex rings around the EPs that the pass may edit


class _Greedy(Editor):
    def __init__(self, m: EditMesh, floor: float, mean_drop: float, smooth_iters: int,
                 two_step: bool = True):
        super().__init__(m, floor, mean_drop, smooth_iters)
        self.two_step = two_step

    def visit(self, v: int) -> set[int]:
        """Try the edits around EP v, fewest EPs left first; failing those, an edit that keeps
        the EP count followed by one, around the vertices it changed, that lowers it. Returns
        the vertices to revisit (empty: nothing done)."""
        m = self.m
        if not m.is_ep(v):
            return set()
        cands = self.candidates(v, 0)
        for edit in cands:
            token = self.commit(edit)
            if token:
                return self.revisit(token[-1])
        if not self.two_step:
            return set()
        for edit in cands:
            if edit[0] != 0:
                continue
            token = self.commit(edit, neutral=True)
            if not token:
                continue
            added = token[-1]
            changed = {u for t in added for u in t if m.vq[u] and m.is_ep(u)}
            for u in sorted(changed):
                for e2 in self.candidates(u, -1):
                    t2 = self.commit(e2)
                    if t2:
                        return self.revisit(added) | self.revisit(t2[-1])
            self.take_back(token)
        return set()


class CleanupRegion:
    """The part of a mesh a clean-up edits: the quads within ``rings`` vertex rings of the
    EPs, with the cut around them (whose valences stay) and the frozen vertices."""

    def __init__(self, points, quads, region, fixed, rings: int = _RINGS):
        self.pts = np.array(points, dtype=np.float64, copy=True)
        self.qs = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
        n = len(self.pts)
        self.reg = np.zeros(len(self.qs), np.int64) if region is None else np.asarray(region)
        self.on_boundary = boundary_vertex_mask(self.qs, n)
        self.frozen = self.on_boundary.copy()
        if fixed is not None:
            self.frozen |= np.asarray(fixed, bool)
        deg = np.bincount(self.qs.ravel(), minlength=n)
        self.eps = ~self.frozen & (deg != 4) & (deg > 0)
        sel = self.eps.copy()
        for _ in range(rings):
            sel[self.qs[sel[self.qs].any(axis=1)].ravel()] = True
        self.inside = sel[self.qs].any(axis=1)
        self.outer = boundary_vertex_mask(self.qs[self.inside], n) & ~self.on_boundary

    def assemble(self, m: EditMesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(points, quads, region) of the whole mesh with the edited part ``m`` put back."""
        keep = [t for t in m.q if t is not None]
        keep_r = [r for t, r in zip(m.q, m.r) if t is not None]
        out_q = np.vstack([self.qs[~self.inside], np.array(keep, np.int64).reshape(-1, 4)])
        out_r = np.concatenate([self.reg[~self.inside], np.array(keep_r, dtype=self.reg.dtype)])
        return m.p[:m.n_used], out_q, out_r


def reduce_eps(points: np.ndarray, quads: np.ndarray, region: np.ndarray | None = None,
               fixed: np.ndarray | None = None, *, floor: float = 0.5, mean_drop: float = 0.02,
               max_edits: int | None = None, smooth_iters: int = 6, two_step: bool = True
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:
    """Lower ``N_ep + N_cep`` by diagonal collapses and edge flips (module docstring).

    ``points`` (n, 2), ``quads`` (m, 4) counter-clockwise, ``region`` (m,) region ids,
    ``fixed`` (n,) vertices that must not move. Returns (points, quads, region, counts);
    merged vertices are left unused in ``points`` (the caller compacts).
    """
    counts = {"ep_collapse": 0, "ep_flip": 0}
    if len(np.asarray(quads).reshape(-1, 4)) == 0:
        pts = np.array(points, dtype=np.float64, copy=True)
        reg = np.zeros(0, np.int64) if region is None else np.asarray(region)
        return pts, np.asarray(quads, dtype=np.int64).reshape(-1, 4), reg, counts
    cut = CleanupRegion(points, quads, region, fixed)
    if not cut.eps.any():
        return cut.pts, cut.qs, cut.reg, counts
    inside = cut.inside
    m = EditMesh(cut.pts, cut.qs[inside], cut.reg[inside], cut.frozen | cut.outer, cut.outer)
    cl = _Greedy(m, floor, mean_drop, smooth_iters, two_step)
    eps = cut.eps
    budget = max_edits if max_edits is not None else 4 * int(eps.sum())
    visit_eps(m, eps, cl.visit, budget)
    pts, out_q, out_r = cut.assemble(m)
    return pts, out_q, out_r, cl.counts
