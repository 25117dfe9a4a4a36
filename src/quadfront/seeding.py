"""Boundary seeds: curvature-adaptive (paper eq. 1), conformal on shared curves, even per chain.

Size rule. Eq. 1 writes the seed size as ``s(i) = k(i) * rho(i)``, ``rho`` the radius of the
circumcircle of three consecutive input points and ``k`` a coefficient normalising the total
to the approximate size ``s_a``. We keep the form but fix ``k = 2 pi / N``, N the edges per
full turn (``elements_per_turn``, ``sizing.DEFAULT_ELEMENTS_PER_TURN``), instead of
normalising globally, and bound by the local size h(x) of the ``sizing.Sizing`` (``s_a``
everywhere for a plain size)::

    s(i) = clip(k * rho(i), h(x_i) * floor_ratio, h(x_i))

floor_ratio = min(1/8, pi/N) (``Sizing.floor_ratio``): every curve of radius at least h / 2
gets its N edges per turn (N = 20 by default); smaller ones get edges of h * floor_ratio. Only
curves count: a vertex and both its neighbours turning by less than a corner (a lone smooth
vertex between corners belongs to a coarse outline).

Why not the global normalisation: ``rho`` is infinite on straight parts, so the sum only sees
the curves and would move edges between unrelated parts of the boundary (a fillet's size would
depend on how long the straight sides are); and normalising a circle to ``l_tot / s_a`` edges
gives ``s = s_a`` whatever its radius, too coarse to resolve a circle of radius ~ ``s_a``. The
upper bound h does the normalising instead: straight and gently curved parts get exactly
h, a curve is refined only where h would turn by more than ``k`` per edge, and no
curvature refines below the floor. Since ``k`` is the same constant on every boundary, the
paper's averaged coefficient ``(k1 + k2) / 2`` of a shared curve is ``k`` itself: each shared
curve is seeded once and both regions use the same seeds. Where a size field varies along an
input edge, points are added on it first (``sizing.subdivide``; never corners, pins or
curvature), so the sizes follow the field between input vertices too; so they are on a long
edge between two fine ends (a fillet's, a notch's: ``sizing.split_flat_edges``), along which
the size grows back by the gradation instead of staying at its ends' size.

Two further caps keep every chain even (>= 2 edges, >= 4 for a closed chain) without abrupt
jumps: a chain of length ``L`` caps its sizes at ``L / 2`` (``L / 4`` closed), and sizes are
graded along the rings (``|ds/dt| <= g``: the gradation's slope ``sizing.slope``, at most
``sizing.RING_SLOPE`` = 0.35, so neighbouring spacings differ by a factor of at most 1.42,
across corners too).
Seeds are placed by arc length so that ``integral 1 / s`` is equal between consecutive seeds,
the edge count of each chain being that integral made even (coarsening by at most 10 %,
otherwise refining; a chain refined a lot hands its real spacing to its neighbours through the
gradation).

Across the domain, rings bound each other too: a seed is at most ``g_across`` (0.3,
``sizing.SPATIAL_SLOPE``) times its distance coarser than any seed of another ring, the
grading of the interior size field.
Without it a small hole next to a coarse side (a tiny hole by a re-entrant corner, an islet
near the shore) put 5x longer boundary edges right across a one-element gap from its seeds,
and the fronts met there in slivers.
"""
from __future__ import annotations

import math
import numpy as np

from quadfront.arclength import cyclic_envelope, integral_inverse_size, thin
from quadfront.domain import Domain
from quadfront.errors import DomainError
from quadfront.fidelity import (DEFAULT_TOLERANCE, PIN_ROUNDS, Tolerance, project,
                                 zigzag_vertices)
from quadfront.placement import Seeds, coarse_vertices, off_tolerance, place
from quadfront.geometry import coordinate_keys, polygon_area
from quadfront.sizing import MIN_SIZE_DIVISOR  # noqa: F401  (re-exported: validation floors)
from quadfront.sizing import (Sizing, check_count, check_size, feature_size, split_flat_edges,
                              subdivide)

CORNER_TURN = math.pi / 6
"""An input vertex turning the boundary by more than this (30 degrees) is kept as a seed."""
AREA_BUDGET = 2.5e-3
"""The seed edges together cut off at most this fraction of the domain's area."""
DENSE_TRACE = 0.5
"""An input vertex the boundary tolerance keeps becomes a corner when both its edges are at
least this times the local seed size long (a coarse outline's real corner), otherwise a seed
inside its chain (``fidelity.pin_steps``; a densely traced curve, where corners would cut the
chains into many short ones, each of an even count)."""

LFS_FACTOR = 0.0
"""Where the boundary across the domain is d away, seeds are at most this times d apart.

0 turns the narrow-part bound off (the default: on the held-out set, refining narrow parts
made more fronts meet and lowered quality more than it helped)."""
ACROSS_ARC = 2.5  # a boundary point is across when the way along the ring exceeds this x distance

COARSEN = 1.1
"""Rounding a chain's edge count to even may coarsen its spacing by at most this factor."""
REFINE_TOLERANCE = 0.9
"""A chain that rounding refines below this factor passes its spacing on to its neighbours."""

MERGE_FRACTION = 1e-2
"""Input vertices closer than this times the smallest target size (s_a / MIN_SIZE_DIVISOR)
along the boundary are merged into one (see ``_merge_close``).

Why 1 %: the merged vertex moves the boundary by less than 1 % of the finest element the
size function ever asks for, far below what any element can resolve; keeping such an edge
forces seeds of that length, and grading from it up to the floor needs about
ln(100) / GRADATION ~ 13 extra elements each way along the boundary and as many rings into
the domain (a ~1e-6 edge next to s_a = 0.03 needs five orders of magnitude: minutes of
fallbacks). A real feature of 1 % of the finest element is not meshable as a feature anyway."""
_MERGE_ROUNDS, _ARC_MARGIN = 64, 0.95

_GRADATION_SWEEPS = 50
_ROUNDING_PASSES = 8


def seed(domain: Domain, size: float | Sizing, max_elements: int = 5_000_000, *,
         boundary_tolerance: object = None, keep_vertices: bool = False, keep=()) -> Seeds:
    """Seed the boundary of ``domain`` with approximate size ``size`` (paper §3.1, eq. 1).

    ``size`` is ``s_a`` in domain units, or the ``sizing.Sizing`` of a size field (its
    ``size`` the largest, its ``region_size`` indexed like ``domain.regions``). Every seed edge
    stays within ``boundary_tolerance`` (``fidelity.Tolerance``; default 0.05 times the local
    element size: the edge's length, clipped to [the size floor, s_a]) of the input boundary
    it cuts across: the input vertex farthest from an edge beyond it becomes a corner, round
    after round. ``keep_vertices`` makes every input vertex a seed, ``keep`` (k, 2) those at
    its coordinates (``fidelity.pin_steps``: inside the chains, whose counts stay even). A tolerance of the user's own first lets the
    zigzags of a noisy trace go (``fidelity.zigzag_vertices``).

    Raises SizeError for a size that is not a positive finite number or that would give more
    than ``max_elements`` quads, DomainError for rings that cannot be seeded (too few points,
    zero area, an edge used by more than two rings).
    """
    sizing = size if isinstance(size, Sizing) else Sizing(size=check_size(size))
    s_a, floor = sizing.size, sizing.floor
    given = _rings(domain)
    rings = _merge_close(given, MERGE_FRACTION * floor)
    merged = sum(len(r) for _, _, r in rings) < sum(len(r) for _, _, r in given)
    area = sum(abs(polygon_area(ring, centred=True)) * (1 if j == 0 else -1)
               for _, j, ring in rings)
    perimeter = sum(float(np.linalg.norm(np.roll(ring, -1, 0) - ring, axis=1).sum())
                    for _, _, ring in rings)
    if sizing.uniform:
        interior = area / s_a**2
    else:
        interior = sum(sizing.count(r.to_shapely(), k) for k, r in enumerate(domain.regions))
    what = f"size {s_a:g}" if sizing.uniform else "the size field"
    check_count(interior + perimeter / s_a, max_elements, what)
    added = None
    if sizing.grid is not None:
        rings, added = subdivide(rings, sizing)

    tolerance = Tolerance.parse(boundary_tolerance)
    rings, added = _split_flat(rings, added, sizing, tolerance)
    zigzag = None
    if str(tolerance) != DEFAULT_TOLERANCE and not keep_vertices:
        zigzag = zigzag_vertices(rings, float(tolerance.at(floor)))
    seeds = None
    for corner_turn in (CORNER_TURN, 0.0):
        kept = np.zeros(0, np.int64)
        pins = None
        for _ in range(PIN_ROUNDS):
            b = _Boundary(rings, corner_turn, zigzag if corner_turn else None, kept, added)
            b.g, b.g_across = sizing.ring_slope, sizing.spatial_slope
            if pins is None:
                pins = (np.isin(coordinate_keys(b.xy), coordinate_keys(keep))
                        | keep_vertices) & b.input_v
            b.size_function(sizing, tolerance)
            b.chains()
            b.cap_short_chains()
            b.grade()
            b.bound_across_rings()
            b.count_edges()
            b.match_rounding()
            check_count(interior + float(b.chain_edges.sum()), max_elements, what)
            seeds = place(b, len(domain.regions), pins)
            off = off_tolerance(b, tolerance, floor, AREA_BUDGET * area, s_a)
            if len(off) and len(sizing.flat):  # a level curve (sizing.bands) is no outline
                off = off[~np.isin(coordinate_keys(b.xy[off]), coordinate_keys(sizing.flat))]
            if not len(off):
                break
            # the input vertex farthest from each chord beyond the tolerance is kept: as a
            # corner of a coarse outline (sizes, chains and counts are made again around it),
            # as a seed inside its chain on a densely traced one
            coarse = coarse_vertices(b, DENSE_TRACE)[off]
            kept = np.union1d(kept, off[coarse])
            pins[off[~coarse]] = True
        else:
            # still off after the rounds: every input vertex of the chains is a seed
            seeds = place(b, len(domain.regions), b.input_v)
            off_tolerance(b, tolerance, floor)
        seeds.deviation = b.deviation
        if merged:
            # micro-edges merged: the seeds go back onto the input boundary (moving by less
            seeds.points = project(seeds.points, np.concatenate(  # than the merge distance)
                [np.stack([r, np.roll(r, -1, axis=0)], axis=1) for _, _, r in given]))
        seeds.kept_for_tolerance = len(kept) + int(pins.sum()) * (not keep_vertices)
        if _simple(seeds):
            break
        # Seeds cut across an input vertex that turns by less than the corner angle and the
        # chord met another part of the boundary (a sliver): keep every input vertex.
    return seeds


def _split_flat(rings, added, sizing: Sizing, tolerance: Tolerance):
    """``sizing.split_flat_edges`` on the graded sizes of a first seeding pass."""
    b = _Boundary(rings, CORNER_TURN, None, None, added)
    b.g, b.g_across = sizing.ring_slope, sizing.spatial_slope
    b.size_function(sizing, tolerance)
    b.chains()
    b.cap_short_chains()
    b.grade()
    return split_flat_edges(rings, added, b.s_v[b.gv], b.g, sizing.size)


def _kept_neighbours(prv: np.ndarray, nxt: np.ndarray, start: np.ndarray, counts: np.ndarray,
                     drop: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Each ring vertex's neighbours among the vertices ``drop`` keeps (all when None)."""
    if drop is None or not drop.any():
        return prv, nxt
    prv, nxt = prv.copy(), nxt.copy()
    for a, n in zip(start.tolist(), counts.tolist()):
        kept = a + np.flatnonzero(~drop[a:a + n])
        if len(kept) >= 3:
            prv[kept], nxt[kept] = np.roll(kept, 1), np.roll(kept, -1)
    return prv, nxt


def _simple(seeds: Seeds) -> bool:
    """Whether every region's seeded boundary is still a valid polygon with holes."""
    import shapely

    for loops in seeds.loops:
        poly = shapely.Polygon(seeds.points[loops[0]], [seeds.points[lp] for lp in loops[1:]])
        if not poly.is_valid:
            return False
    return True


def _rings(domain: Domain) -> list[tuple[int, int, np.ndarray]]:
    """(region, ring index, coordinates) of every ring, open, exterior CCW and holes CW."""
    if not domain.regions:
        raise DomainError("domain has no regions")
    out = []
    for r, region in enumerate(domain.regions):
        for j, ring in enumerate((region.exterior, *region.holes)):
            name = f"ring {j} of region {r}"
            ring = np.asarray(ring, dtype=np.float64)
            if ring.ndim != 2 or ring.shape[1] != 2:
                raise DomainError(f"{name} is not an (n, 2) coordinate array")
            if not np.isfinite(ring).all():
                raise DomainError(f"{name} has non-finite coordinates")
            keep = np.any(ring != np.roll(ring, 1, axis=0), axis=1)
            if len(ring) > 1 and not keep.any():
                keep[0] = True
            ring = ring[keep]
            if len(ring) < 3:
                raise DomainError(f"{name} has fewer than 3 distinct points")
            area = polygon_area(ring, centred=True)
            if area == 0:
                raise DomainError(f"{name} has zero area near ({ring[0, 0]:.6g}, {ring[0, 1]:.6g})")
            if (area < 0) == (j == 0):
                ring = ring[::-1]
            out.append((r, j, ring))
    return out


def _merge_close(rings: list[tuple[int, int, np.ndarray]],
                 tol: float) -> list[tuple[int, int, np.ndarray]]:
    """Drop input vertices joined to a ring neighbour by an edge shorter than ``tol``.

    Micro-edges (the ~1e-6 edges shapely's ``buffer`` leaves on a smooth curve) are benign mess,
    but seeding would keep both ends and grade over orders of magnitude. Of the two ends of a
    short edge the one that matters less goes: a junction of rings (shared curves, touching
    rings) never goes, otherwise the vertex with the smaller turn goes (so a real corner
    chamfered by a micro-edge stays one corner, with the turn of both ends), ties by
    coordinates. Each round drops, in every run of adjacent candidates, the lowest only
    where a neighbour is a candidate too, so the boundary moves by at most about ``tol``
    per vertex. Every decision depends only on the global vertex (coordinates, its two
    neighbours, junction status): both sides of a shared curve drop the same vertices and
    stay identical. A ring that would keep fewer than three vertices is left as it is.
    """
    if not tol > 0:
        return rings
    for _ in range(_MERGE_ROUNDS):
        b = _Boundary(rings)
        short = b.seglen < tol * (1 + 1e-12)
        if not short.any():
            break
        junction = b.junction_v[b.gv]
        # priority: turn, then global id (coordinate order); junctions highest
        turn = np.where(junction, np.inf, b.turn)
        rank = np.lexsort((b.gv, turn))
        key = np.empty(len(rank), np.int64)
        key[rank] = np.arange(len(rank))
        # one key per global vertex (the turn is bitwise the same from both sides)
        gkey = np.full(len(b.xy), -1, np.int64)
        np.maximum.at(gkey, b.gv, key)
        k, kn, kp = gkey[b.gv], gkey[b.gv[b.nxt]], gkey[b.gv[b.prv]]
        cand = ~junction & ((short & (k < kn)) | (short[b.prv] & (k < kp)))
        cand_v = np.zeros(len(b.xy), bool)
        cand_v[b.gv[cand]] = True
        blocked = (cand_v[b.gv[b.nxt]] & (kn < k)) | (cand_v[b.gv[b.prv]] & (kp < k))
        drop_v = np.zeros(len(b.xy), bool)
        drop_v[b.gv[cand & ~blocked]] = True
        if not drop_v.any():
            break
        out = []
        for i, (r, j, ring) in enumerate(rings):
            keep = ~drop_v[b.gv[b.start[i]: b.start[i] + b.count[i]]]
            out.append((r, j, ring[keep] if keep.sum() >= 3 else ring))
        rings = out
    return rings


class _Boundary:
    """All rings concatenated, with global vertex ids, chains and sizes; one seeding pass."""

    g, g_across = 0.35, 0.3  # gradation slopes along and across rings (``sizing.Sizing``)

    def __init__(self, rings: list[tuple[int, int, np.ndarray]],
                 corner_turn: float = CORNER_TURN, zigzag: np.ndarray | None = None,
                 kept: np.ndarray | None = None, added: np.ndarray | None = None) -> None:
        self.region = np.array([r for r, _, _ in rings])
        self.ring_index = np.array([j for _, j, _ in rings])
        counts = np.array([len(ring) for _, _, ring in rings])
        self.start = np.concatenate(([0], np.cumsum(counts)[:-1]))
        self.count = counts
        xy = np.concatenate([ring for _, _, ring in rings])
        m = len(xy)
        self.ring_of = np.repeat(np.arange(len(rings)), counts)
        local = np.arange(m) - self.start[self.ring_of]
        self.local = local
        self.nxt = np.where(local == counts[self.ring_of] - 1, self.start[self.ring_of],
                            np.arange(m) + 1)
        self.prv = np.where(local == 0, self.start[self.ring_of] + counts[self.ring_of] - 1,
                            np.arange(m) - 1)

        # Shared boundaries carry bitwise identical coordinates: identify vertices by value
        # (+ 0.0 merges -0.0 with 0.0; complex sorts by x then y, faster than rows).
        as_complex = np.ascontiguousarray(xy + 0.0).view(np.complex128).reshape(-1)
        _, first, gv = np.unique(as_complex, return_index=True, return_inverse=True)
        self.gv = gv.reshape(-1)
        self.xy = xy[first]
        nv = len(self.xy)

        a, b = self.gv, self.gv[self.nxt]
        key = np.minimum(a, b) * nv + np.maximum(a, b)
        _, eid, ecount = np.unique(key, return_inverse=True, return_counts=True)
        self.eid = eid.reshape(-1)
        if (ecount > 2).any():
            p = int(np.flatnonzero(ecount[self.eid] > 2)[0])
            raise DomainError(f"an edge near {self._at(p)} is used by more than two rings")
        self.other = np.full(m, -1)
        order = np.argsort(self.eid, kind="stable")
        pair = ecount[self.eid[order]] == 2
        p, q = order[pair][0::2], order[pair][1::2]
        if (self.ring_of[p] == self.ring_of[q]).any():
            i = int(p[self.ring_of[p] == self.ring_of[q]][0])
            raise DomainError(f"ring {self.ring_index[self.ring_of[i]]} of region "
                              f"{self.region[self.ring_of[i]]} runs twice along the edge near "
                              f"{self._at(i)}")
        if (a[p] == a[q]).any():
            i = int(p[a[p] == a[q]][0])
            raise DomainError(f"region {self.region[self.ring_of[i]]} overlaps another region "
                              f"along the edge near {self._at(i)}")
        self.other[p], self.other[q] = self.ring_of[q], self.ring_of[p]

        # zigzag (a tolerance of the user's own): vertices a noisy trace's zigzags leave within
        # the tolerance turn by nothing, the others turn towards the next kept vertex; so do
        # the points a size field added on input edges (``sizing.subdivide``)
        drop = zigzag if added is None else added if zigzag is None else zigzag | added
        prv, nxt = _kept_neighbours(self.prv, self.nxt, self.start, counts, drop)
        self.kprv, self.knxt = prv, nxt
        u = xy - xy[prv]
        w = xy[nxt] - xy
        cross = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
        dot = np.einsum("ij,ij->i", u, w)
        self.turn = np.arctan2(np.abs(cross), dot)
        chord = np.linalg.norm(u + w, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1) * chord / (2 * np.abs(cross))
        self.rho = np.where((cross == 0) | (self.turn > corner_turn), np.inf, rho)
        if drop is not None:
            self.turn[drop], self.rho[drop] = 0.0, np.inf
        self.input_v = np.ones(nv, dtype=bool)  # an input vertex, not one a field added
        if added is not None:
            self.input_v[self.gv[added]] = False
        self.seglen = np.linalg.norm(xy[self.nxt] - xy, axis=1)

        # A junction: the rings along the edge before and after differ, or another ring (or
        # this one again) touches the vertex without running along it.
        occurrences = np.bincount(self.gv, minlength=nv)
        lab_in, lab_out = self.other[self.prv], self.other
        junction = (lab_in != lab_out) | (occurrences[self.gv] > 1 + (lab_out >= 0))
        self.junction_v = np.zeros(nv, dtype=bool)
        self.junction_v[self.gv[junction]] = True
        self.corner_v = np.zeros(nv, dtype=bool)
        self.corner_v[self.gv[(self.turn > corner_turn) | junction]] = True
        if kept is not None:
            self.corner_v[kept] = True

    def _at(self, p: int) -> str:
        x, y = self.xy[self.gv[p]]
        return f"({x:.6g}, {y:.6g})"

    def size_function(self, sizing: Sizing, tolerance: Tolerance | None = None) -> None:
        """Eq. 1 with k = 2 pi / N on curves, bounded to [h * floor_ratio, h] per vertex (h the
        local size of ``sizing``, per region).

        On a curve the boundary tolerance bounds k too: an edge of length c across an arc of
        radius rho runs c^2 / (8 rho) from it, so a tolerance of t times the element size asks
        for k <= 8 t and one of t domain units for s <= sqrt(8 rho t), each with the margin of
        the edge count's rounding (COARSEN).

        Narrow parts also bound the size: a vertex whose distance to another part of the
        boundary (across the domain, not its own neighbourhood) is ``d`` gets at most
        ``LFS_FACTOR * d``, so a channel thinner than ``s_a`` still gets elements across it.
        """
        s_a, n = sizing.size, sizing.elements_per_turn
        h = sizing.at(self.xy[self.gv], self.region[self.ring_of])
        k = 2 * math.pi / n if n > 0 else np.inf
        # on a curve: the vertex and both neighbours turn by less than a corner (a lone
        # smooth vertex between corners is a coarse outline's, not a curve: no refinement)
        smooth = np.isfinite(self.rho)
        curve = smooth & smooth[self.kprv] & smooth[self.knxt]
        if len(sizing.flat):  # a level curve of the field (sizing.bands), not geometry
            curve &= ~np.isin(coordinate_keys(self.xy[self.gv]), coordinate_keys(sizing.flat))
        s = np.where(curve, k * self.rho, np.inf)
        if tolerance is not None:
            if tolerance.relative:
                fine = min(k, _ARC_MARGIN * 8 * tolerance.value / COARSEN) * self.rho
            else:
                fine = _ARC_MARGIN * np.sqrt(8 * self.rho * tolerance.value) / COARSEN
            # (not where the coordinates' rounding is within 1e4 of the size: rho is noise)
            if s_a > 4e4 * np.finfo(np.float64).eps * float(np.abs(self.xy).max()):
                s = np.where(curve, np.minimum(s, fine), s)
        if LFS_FACTOR > 0:
            s = np.minimum(s, LFS_FACTOR * feature_size(self, s_a / LFS_FACTOR, ACROSS_ARC))
        s = np.clip(s, h * sizing.floor_ratio(), h)
        self.s_v = np.full(len(self.xy), s_a)
        np.minimum.at(self.s_v, self.gv, s)

    def chains(self) -> None:
        """Rotate rings to start at a break and cut them into chains, each identified once."""
        m, nr = len(self.gv), len(self.count)
        brk = self.corner_v[self.gv]
        big = np.iinfo(np.int64).max
        first_break = np.minimum.reduceat(np.where(brk, self.local, big), self.start)
        min_gv = np.minimum.reduceat(self.gv, self.start)
        # A ring without corners starts at its lexicographically smallest vertex (smallest
        # global id): the same vertex from both sides of a closed shared curve.
        at_min = np.minimum.reduceat(np.where(self.gv == min_gv[self.ring_of], self.local, big),
                                     self.start)
        rot = np.where(first_break < big, first_break, at_min)
        perm = self.start[self.ring_of] + (self.local + rot[self.ring_of]) % self.count[self.ring_of]

        # Extended layout: every ring followed by a copy of its first vertex.
        ext = np.arange(m) + self.ring_of
        n_ext = m + nr
        appended = self.start + self.count + np.arange(nr)
        self.ring_of_ext = np.empty(n_ext, dtype=np.int64)
        self.ring_of_ext[ext] = self.ring_of
        self.ring_of_ext[appended] = np.arange(nr)
        self.gv_ext = np.empty(n_ext, dtype=np.int64)
        self.gv_ext[ext] = self.gv[perm]
        self.gv_ext[appended] = self.gv[perm[self.start]]
        self.eid_ext = np.full(n_ext, -1)
        self.eid_ext[ext] = self.eid[perm]
        self.seglen_ext = np.zeros(n_ext)
        self.seglen_ext[ext] = self.seglen[perm]
        is_app = np.zeros(n_ext, dtype=bool)
        is_app[appended] = True

        brk_ext = self.corner_v[self.gv_ext] | is_app
        brk_ext[self.start + np.arange(nr)] = True
        bpos = np.flatnonzero(brk_ext)
        is_start = ~is_app[bpos]
        cs = bpos[is_start]
        ce = bpos[np.flatnonzero(is_start) + 1]
        key = np.minimum(self.eid_ext[cs], self.eid_ext[ce - 1])
        _, owner, chain, occ = np.unique(key, return_index=True, return_inverse=True,
                                         return_counts=True)
        chain = chain.reshape(-1)
        self.cs, self.ce, self.chain = cs, ce, chain
        self.owner = owner
        self.shared = occ == 2
        self.forward = ((self.gv_ext[cs] == self.gv_ext[cs[owner[chain]]])
                        & (self.eid_ext[cs] == self.eid_ext[cs[owner[chain]]]))
        self.closed = self.gv_ext[cs[owner]] == self.gv_ext[ce[owner]]
        cum = np.concatenate(([0.0], np.cumsum(self.seglen_ext)))
        self.chain_len = cum[ce[owner]] - cum[cs[owner]]

    def _chain_positions(self, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Extended positions cs..ce (inclusive) of the chain occurrences ``which``, and their
        occurrence index."""
        n = self.ce[which] - self.cs[which] + 1
        rep = np.repeat(np.arange(len(which)), n)
        offs = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
        return self.cs[which][rep] + offs, rep

    def cap_short_chains(self) -> None:
        """Sizes on a chain of length L stay <= L/2 (L/4 closed): >= 2 (4) edges, graded."""
        cap = self.chain_len / np.where(self.closed, 4.0, 2.0)
        pos, rep = self._chain_positions(self.owner)
        np.minimum.at(self.s_v, self.gv_ext[pos], cap[rep])

    def grade(self) -> None:
        """Limit |ds/dt| <= g along every ring, to a fixed point over shared vertices."""
        t = np.cumsum(self.seglen) - self.seglen
        t -= t[self.start][self.ring_of]
        ring_len = np.add.reduceat(self.seglen, self.start)
        # One sweep is exact on rings that share no vertex; shared vertices pass sizes from
        # ring to ring, so sweep again until nothing changes beyond the envelope's rounding.
        sharing = len(self.gv) > len(self.s_v)
        for _ in range(_GRADATION_SWEEPS):
            env, noise = cyclic_envelope(self.s_v[self.gv], t, ring_len, self.ring_of,
                                          self.start, self.count, self.g)
            new = self.s_v.copy()
            np.minimum.at(new, self.gv, env)
            done = not sharing or np.all(new >= self.s_v - noise)
            self.s_v = new
            if done:
                break

    def bound_across_rings(self) -> None:
        """s(i) <= s(j) + g_across |x_i - x_j| for vertices j of the other rings.

        Both sides are thinned to about two points per local size along each ring (the ring
        gradation carries a bound on a kept point to its thinned neighbours), so dense input
        costs no more than the seeds would; then the rings are graded again.
        """
        import shapely

        if len(self.count) < 2:
            return
        g = self.g_across
        for _ in range(2):
            s = self.s_v[self.gv]
            keep = thin(self.seglen, s, self.start, self.count)
            idx = np.flatnonzero(keep)
            if len(idx) > 2_000_000:
                return
            xy = self.xy[self.gv[idx]]
            pts = shapely.points(xy)
            reach = (float(s.max()) - s[idx]) / g
            src = np.flatnonzero(reach > 0)
            if not len(src):
                return
            tree = shapely.STRtree(pts)
            si, ti = tree.query(pts[src], predicate="dwithin", distance=reach[src])
            si = src[si]
            other = self.ring_of[idx[si]] != self.ring_of[idx[ti]]
            si, ti = si[other], ti[other]
            if not len(si):
                return
            bound = s[idx[si]] + g * np.linalg.norm(xy[si] - xy[ti], axis=1)
            new = self.s_v.copy()
            np.minimum.at(new, self.gv[idx[ti]], bound)
            if np.all(new >= self.s_v):
                return
            self.s_v = new
            self.grade()

    def count_edges(self) -> None:
        """Edges per chain: the integral N of 1/s made the nearest even count >= 2 (>= 4 closed),
        but never coarsening by more than COARSEN."""
        s0 = self.s_v[self.gv_ext]
        s1 = np.roll(s0, -1)
        self.s0, self.ds = s0, s1 - s0
        self.phi = integral_inverse_size(self.seglen_ext, s0, s1)
        self.phi_before = np.cumsum(self.phi) - self.phi
        o = self.owner
        self.chain_phi = self.phi_before[self.ce[o]] - self.phi_before[self.cs[o]]
        total = self.chain_phi
        lo = 2 * np.maximum(np.floor(total / 2), 1.0)
        # The nearer even count in the log sense, unless it coarsens by more than COARSEN.
        down = (total * total <= lo * (lo + 2)) & (total <= COARSEN * lo)
        n = np.where(down, lo, lo + 2).astype(np.int64)
        self.chain_edges = np.maximum(n, np.where(self.closed, 4, 2))

    def match_rounding(self) -> None:
        """Pass the spacing of chains that rounding refined a lot on to their neighbours.

        A short chain (N of 2 to 4) can only take 2 or 4 edges; its spacing then differs from
        its neighbours' by up to 2x. Lowering its sizes to the spacing it really gets and
        grading again carries that spacing smoothly into the neighbouring chains.
        """
        for _ in range(_ROUNDING_PASSES):
            factor = self.chain_phi / self.chain_edges
            refined = np.flatnonzero(factor < REFINE_TOLERANCE)
            if len(refined) == 0:
                return
            pos, rep = self._chain_positions(self.owner[refined])
            v = self.gv_ext[pos]
            np.minimum.at(self.s_v, v, self.s_v[v] * factor[refined][rep])
            self.grade()
            self.count_edges()
