"""Boundary fidelity: how far the mesh boundary may run from the input boundary, and keeping it
there.

The rule (one for the seeder, the validator and the quality report): every mesh boundary
vertex lies on the input boundary, and the Hausdorff distance between the mesh boundary and
the input boundary is at most the *boundary tolerance*: by default ``0.05h``, 0.05 times the
local element size (the length of the mesh boundary edge there); a plain number is an
absolute distance in domain units.

The seeder places seeds on the input boundary by arc length; a seed edge is the chord of the
input boundary between its two seeds and skips the input vertices in between. The seeder
keeps, each round, the input vertex farthest from each chord that deviates by more than the
tolerance (``chord_deviation``), until none does: as a corner of a coarse outline, or as a
*pin* of a densely traced one (``pin_steps`` lays the chain's seeds through its pins).
``project`` puts a point of a seed edge back onto the input boundary (boundary splits of the
engine and of the boundary layers put new vertices there).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

__all__ = ["DEFAULT_TOLERANCE", "Tolerance", "chord_deviation", "domain_segments",
           "hausdorff", "input_segments", "pin_steps", "project", "ring_arrays",
           "split_curves", "zigzag_vertices"]

DEFAULT_TOLERANCE = "0.05h"
"""The default boundary tolerance: 0.05 times the local element size."""

PIN_ROUNDS = 24
"""Pinning rounds of the seeder before it keeps every input vertex of the chords still off."""


@dataclass(frozen=True)
class Tolerance:
    """A boundary tolerance: ``value`` times the local element size, or ``value`` domain units."""

    value: float
    relative: bool

    @classmethod
    def parse(cls, spec: object = None) -> Tolerance:
        """``"0.05h"`` (relative to the local element size), a number or ``"0.3"`` (absolute);
        None gives the default. Raises OptionError otherwise."""
        from .errors import OptionError

        if spec is None:
            spec = DEFAULT_TOLERANCE
        if isinstance(spec, Tolerance):
            return spec
        relative = False
        text = spec
        if isinstance(spec, str):
            m = re.fullmatch(r"\s*([-+0-9.eE]+)\s*(h?)\s*", spec)
            if m is None:
                raise OptionError(f"boundary tolerance must be a number (domain units) or a "
                                  f"number followed by h (times the element size), got {spec!r}")
            text, relative = m.group(1), bool(m.group(2))
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise OptionError(f"boundary tolerance must be a number, got {spec!r}") from None
        if not math.isfinite(value) or value <= 0:
            raise OptionError(f"boundary tolerance must be positive, got {spec!r}")
        return cls(value=value, relative=relative)

    def at(self, local_size: np.ndarray | float) -> np.ndarray:
        """The tolerance (domain units) where the local element size is ``local_size``."""
        s = np.asarray(local_size, dtype=np.float64)
        return self.value * s if self.relative else np.full(s.shape, self.value)

    def __str__(self) -> str:
        return f"{self.value:g}h" if self.relative else f"{self.value:g}"


def chord_deviation(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k,) distance of each point ``p[i]`` to the segment ``a[i] b[i]``."""
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * ab - p, axis=1)


def pin_steps(phi_a: float, phi_b: float, phi_pins: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """Seed positions (in the integral of 1/s) of a chain from ``phi_a`` to ``phi_b`` through
    the pins (increasing ``phi_pins`` strictly inside), and the seed index of each pin.

    The pins cut the chain into gaps; each gap gets its own rounded number of edges (at least
    one) evenly spaced in the integral, and the chain's total is made even by one more edge in
    the gap whose edges are longest: the spacing between pins is what the size function asks,
    as between corners, without making each gap even.
    """
    knots = np.concatenate(([phi_a], phi_pins, [phi_b]))
    gap = np.diff(knots)
    k = np.maximum(np.rint(gap), 1).astype(np.int64)
    if k.sum() % 2:
        k[int(np.argmax(gap / k))] += 1
    idx = np.cumsum(k)
    n = int(idx[-1])
    steps = np.interp(np.arange(1, n), np.concatenate(([0], idx)), knots)
    return steps, idx[:-1]


def hausdorff(a_segs: np.ndarray, b_segs: np.ndarray, samples: int = 4
              ) -> tuple[float, float]:
    """Hausdorff distance between two sets of segments ``(k, 2, 2)``, densified: each segment's
    ends and ``samples`` interior points are measured against the other set. Returns
    (max over a of the distance to b, max over b of the distance to a)."""
    import shapely

    def one_way(src: np.ndarray, dst: np.ndarray) -> float:
        if not len(src) or not len(dst):
            return 0.0 if not len(src) else math.inf
        t = np.linspace(0.0, 1.0, samples + 2)
        pts = (src[:, None, 0] + t[None, :, None] * (src[:, None, 1] - src[:, None, 0]))
        tree = shapely.STRtree(shapely.linestrings(dst))
        _, d = tree.query_nearest(shapely.points(pts.reshape(-1, 2)), return_distance=True,
                                  all_matches=False)
        return float(d.max())

    return one_way(a_segs, b_segs), one_way(b_segs, a_segs)


def zigzag_vertices(rings: list[tuple[int, int, np.ndarray]], tol: float) -> np.ndarray:
    """(n,) bool over the rings' vertices (concatenated): those a Douglas-Peucker
    simplification within ``tol`` drops (topology kept): a noisy trace's zigzags, which the
    seeder then treats as neither corners nor curvature. Rings that touch another ring keep
    every vertex (both sides of a shared curve must seed alike)."""
    import shapely

    coords = [ring for _, _, ring in rings]
    drop = [np.zeros(len(c), dtype=bool) for c in coords]
    allxy = np.concatenate(coords) + 0.0
    owner = np.repeat(np.arange(len(coords)), [len(c) for c in coords])
    _, inv, cnt = np.unique(allxy.view(np.complex128).reshape(-1), return_inverse=True,
                            return_counts=True)
    shared = np.zeros(len(coords), dtype=bool)
    shared[owner[cnt[inv.reshape(-1)] > 1]] = True
    for i, ring in enumerate(coords):
        if shared[i] or len(ring) < 4:
            continue
        simple = np.asarray(shapely.simplify(shapely.LinearRing(ring), tol,
                                             preserve_topology=True).coords)[:-1]
        if len(simple) < 3:
            continue
        kept = np.isin((ring + 0.0).view(np.complex128).reshape(-1),
                       (simple + 0.0).view(np.complex128).reshape(-1))
        drop[i] = ~kept
    return np.concatenate(drop)


def project(xy: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """(k, 2) nearest points to ``xy`` on the segments ``segs`` ``(m, 2, 2)``."""
    import shapely

    if not len(xy):
        return xy.copy()
    tree = shapely.STRtree(shapely.linestrings(segs))
    near = tree.query_nearest(shapely.points(xy), all_matches=False)[1]
    a, b = segs[near, 0], segs[near, 1]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    return a + t[:, None] * ab


def domain_segments(regions: list) -> np.ndarray:
    """Segments ``(k, 2, 2)`` of the boundary of ``regions`` (``(exterior, holes)`` coordinate
    arrays, open rings); curves shared by two regions cancel."""
    segs = np.concatenate([np.stack([r, np.roll(r, -1, axis=0)], axis=1)
                           for ext, holes in regions for r in (ext, *holes)])
    flip = (segs[:, 0, 0] > segs[:, 1, 0]) | (
        (segs[:, 0, 0] == segs[:, 1, 0]) & (segs[:, 0, 1] > segs[:, 1, 1]))
    canon = np.where(flip[:, None, None], segs[:, ::-1], segs).reshape(-1, 4)
    rows, counts = np.unique(canon, axis=0, return_counts=True)
    return rows[counts == 1].reshape(-1, 2, 2)


def input_segments(domain: object) -> np.ndarray:
    """``domain_segments`` of a ``quadfront.domain.Domain``."""
    return domain_segments([(np.asarray(r.exterior, dtype=np.float64),
                             [np.asarray(h, dtype=np.float64) for h in r.holes])
                            for r in domain.regions])


def ring_arrays(domain: object) -> list[np.ndarray]:
    """Every ring of a ``quadfront.domain.Domain`` (exteriors and holes of every region, shared
    curves once per region), as open ``(n, 2)`` coordinate arrays."""
    return [np.asarray(r, dtype=np.float64) for reg in domain.regions
            for r in (reg.exterior, *reg.holes)]


def split_curves(a: np.ndarray, b: np.ndarray, mid: np.ndarray, rings: list[np.ndarray]
                 ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The input curve each split seed edge ``a[i] b[i]`` is the chord of: the shorter arc of
    its ring from ``a[i]`` to ``b[i]`` (near a neck, the nearest boundary point of ``mid[i]``
    can be across it). Per edge: ``mid[i]`` projected onto that curve, the input vertices the
    edge skips ``(k, 2)``, and the curve's segments ``(g, 2, 2)``; an edge on no one ring
    gets the nearest boundary point and no vertices."""
    import shapely

    segs = np.concatenate([np.stack([r, np.roll(r, -1, axis=0)], axis=1) for r in rings])
    ring_of = np.concatenate([np.full(len(r), k) for k, r in enumerate(rings)])
    first = np.concatenate([[0], np.cumsum([len(r) for r in rings])[:-1]])
    nearest = project(mid, segs)
    none = np.zeros((0, 2))
    out = [(nearest[i], none, segs[:0]) for i in range(len(mid))]
    if not len(mid):
        return out
    seg_len = np.hypot(*(segs[:, 1] - segs[:, 0]).T)
    tree = shapely.STRtree(shapely.linestrings(segs))
    found: list[list[dict[int, float]]] = []
    for xy in (a, b):
        idx = tree.query_nearest(shapely.points(xy), all_matches=True)
        at: list[dict[int, float]] = [{} for _ in range(len(xy))]
        for i, g in idx.T:
            ab = segs[g, 1] - segs[g, 0]
            ll = float(ab @ ab)
            t = float(np.clip((xy[i] - segs[g, 0]) @ ab / ll, 0.0, 1.0)) if ll > 0 else 0.0
            at[i].setdefault(int(ring_of[g]), float(g - first[ring_of[g]]) + t)
        found.append(at)
    for i in range(len(mid)):
        common = set(found[0][i]) & set(found[1][i])
        if not common:
            continue
        k = min(common)
        n, o = len(rings[k]), first[k]
        cum = np.concatenate([[0.0], np.cumsum(seg_len[o:o + n])])

        def arc(u: float) -> float:
            g = min(int(u), n - 1)
            return cum[g] + (u - g) * seg_len[o + g]

        ua, ub = found[0][i][k], found[1][i][k]
        if (arc(ub) - arc(ua)) % cum[-1] > 0.5 * cum[-1]:
            ua, ub = ub, ua
        span = (ub - ua) % n
        g = o + (math.floor(ua) + np.arange(math.floor(span) + 2)) % n
        v = (math.floor(ua) + 1 + np.arange(math.ceil(span) + 1)) % n
        v = v[((v - ua) % n > 1e-9) & ((v - ua) % n < span - 1e-9)]
        out[i] = (project(mid[i][None], segs[g])[0], rings[k][v], segs[g])
    return out
