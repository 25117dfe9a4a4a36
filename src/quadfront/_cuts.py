"""Regions cut along embedded curves into pieces that mesh conformally (``quadfront.embed``).

The mesher already meshes regions that share curves conformally (both sides carry the same
seeds) and cuts a region whose boundary touches itself into simple pieces joined by chords
(`quadfront._touching`). An embedded curve becomes such a cut:

1. **Noding.** Curves are made to meet the rings and each other at vertices of both, bitwise:
   a curve vertex within the noding tolerance of a ring vertex takes its coordinates, a curve
   end on a ring edge is inserted into that edge (into every ring holding it: a shared curve
   stays shared), crossings become vertices of both. Curves are split where they touch a
   ring; each part belongs to the region its first segment lies in.
2. **Chords from free tips.** A curve end that touches nothing (a crack tip) is joined to the
   nearest geometry by a straight chord, mostly continuing the curve (`_chords.tip_chord`);
   it may land on a ring, on a curve or on an earlier chord. A point inside a region that
   cannot be pinned after meshing (`quadfront._pinning`), or that lies on a chord, gets a
   straight chord through it (`_chords.point_chord`).
3. **Pieces.** A face that a curve still leaves on both sides (a cut from a hole to the
   exterior) gets a chord across (`_chords.mend_pinches`); then the region's rings with its
   curves and chords are cut into faces with simple boundaries (`_touching.pieces`).

The chords are seeded like shared curves; they are neither constraints nor reported. The
curve vertices are returned as ``keep``: the seeder makes every one a seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from quadfront import _touching
from quadfront._chords import _cross, insert_point, mend_pinches, on_lines, point_chord, \
    tip_chord
from quadfront.errors import DomainError
from quadfront.geometry import coordinate_keys as _key

__all__ = ["Cut", "cut"]


@dataclass
class Cut:
    """The pieces of a domain cut along its embedded curves."""

    pieces: object                 # Domain of the pieces (regions: simple polygons with holes)
    owner: np.ndarray              # (p,) the user's region of each piece
    keep: np.ndarray               # (k, 2) coordinates that must be seeds (curve vertices)
    points: list = field(default_factory=list)   # [(constraint index, xy, region)] to pin
    chords: int = 0                # chords added (from tips, through points)
    on_chords: int = 0             # point constraints made vertices of a chord


class _Work:
    """Rings of all regions and the curves (open polylines; a closed one repeats its first
    vertex last) with their regions, edited by noding and chords."""

    def __init__(self, domain, constraints, size: float, chord_points=()):
        self.regions = domain.regions
        self.rings: list[np.ndarray] = []
        self.ring_region: list[int] = []
        for r, region in enumerate(domain.regions):
            for ring in region.rings:
                self.rings.append(np.array(ring, np.float64))
                self.ring_region.append(r)
        self.size = size
        pts = np.concatenate(self.rings)
        span = float(np.ptp(pts, axis=0).max())
        self.span = span
        self.tol = max(1e-9 * span, 64 * np.finfo(np.float64).eps * float(np.abs(pts).max()))
        self.curves: list[np.ndarray] = []
        self.curve_region: list[int | None] = []
        self.points: list[tuple[int, np.ndarray, int | None]] = []
        for k, c in enumerate(constraints):
            if c.kind == "point":
                self.points.append((k, c.xy[0].copy(), c.region))
            else:
                xy = np.vstack([c.xy, c.xy[:1]]) if c.closed else c.xy.copy()
                self.curves.append(xy)
                self.curve_region.append(c.region)
        self.chord_points = set(chord_points)
        self.chords: list[tuple[np.ndarray, int]] = []   # (polyline, region)
        self.n_chords = 0

    # ------------------------------------------------------------------ noding
    def node(self) -> None:
        """Curves meet the rings and each other at common vertices (see the module doc)."""
        if not self.curves:
            return
        self._snap_vertices()
        lines = self.rings + self.curves
        closed = [True] * len(self.rings) + [False] * len(self.curves)
        a, b, owner, local = [], [], [], []
        for i, (line, cl) in enumerate(zip(lines, closed)):
            nxt = np.roll(line, -1, axis=0) if cl else line[1:]
            start = line if cl else line[:-1]
            a.append(start)
            b.append(nxt)
            owner.append(np.full(len(start), i))
            local.append(np.arange(len(start)))
        a, b = np.concatenate(a), np.concatenate(b)
        owner, local = np.concatenate(owner), np.concatenate(local)
        n_ring = len(self.rings)
        tree = shapely.STRtree(shapely.linestrings(np.stack([a, b], axis=1)))
        mine = np.flatnonzero(owner >= n_ring)
        si, ei = tree.query(shapely.linestrings(np.stack([a[mine], b[mine]], axis=1)),
                            predicate="dwithin", distance=self.tol)
        si = mine[si]
        inserts: dict[int, list[tuple[float, np.ndarray]]] = {}
        for s, e in zip(si.tolist(), ei.tolist()):
            if s == e or (owner[s] == owner[e] and abs(local[s] - local[e]) <= 1) or \
                    (owner[e] >= n_ring and e < s):
                continue
            for seg, other in ((s, e), (e, s)):
                for p in (a[other], b[other]):
                    t = self._inside(p, a[seg], b[seg])
                    if t is not None:
                        inserts.setdefault(seg, []).append((t, p.copy()))
            # the same arithmetic for both copies of a shared edge: bitwise the same point
            x = self._crossing(*_ordered(a[s], b[s]), *_ordered(a[e], b[e]))
            if x is not None:
                for seg in (s, e):
                    t = float((x - a[seg]) @ (b[seg] - a[seg]) / _norm2(b[seg] - a[seg]))
                    inserts.setdefault(seg, []).append((t, x))
        by_line: dict[int, dict[int, list]] = {}
        for seg, items in inserts.items():
            by_line.setdefault(int(owner[seg]), {})[int(local[seg])] = items
        for i, per_edge in by_line.items():
            new = _with_inserts(lines[i], per_edge, closed[i])
            if i < n_ring:
                self.rings[i] = new
            else:
                self.curves[i - n_ring] = new

    def _snap_vertices(self) -> None:
        """Curve vertices within the tolerance of a ring vertex (or of an earlier curve's
        vertex) take its coordinates."""
        ring_pts = np.concatenate(self.rings)
        tree = shapely.STRtree(shapely.points(ring_pts))
        seen: list[np.ndarray] = []
        for k, xy in enumerate(self.curves):
            xy = xy.copy()
            i, j = tree.query(shapely.points(xy), predicate="dwithin", distance=self.tol)
            xy[i] = ring_pts[j]
            if seen:
                prev = np.concatenate(seen)
                pi, pj = shapely.STRtree(shapely.points(prev)).query(
                    shapely.points(xy), predicate="dwithin", distance=self.tol)
                free = ~np.isin(pi, i)
                xy[pi[free]] = prev[pj[free]]
            self.curves[k] = _dedupe(xy)
            seen.append(self.curves[k])
        for n, (k, p, r) in enumerate(self.points):
            allv = np.concatenate([ring_pts] + seen) if seen else ring_pts
            d = np.hypot(*(allv - p).T)
            j = int(np.argmin(d))
            if d[j] <= self.tol:
                self.points[n] = (k, allv[j].copy(), r)

    def _inside(self, p, a, b):
        """Parameter t in (0, 1) of p on segment a-b when it lies within the tolerance inside
        it (not at an end), else None."""
        ab = b - a
        ll = _norm2(ab)
        t = float((p - a) @ ab / ll)
        if not 0.0 < t < 1.0:
            return None
        if np.hypot(*(p - (a + t * ab))) > self.tol:
            return None
        if min(np.hypot(*(p - a)), np.hypot(*(p - b))) <= self.tol:
            return None
        return t

    def _crossing(self, a, b, c, d):
        """The point where segments a-b and c-d cross inside both (farther than the tolerance
        from every end), else None."""
        u, v = b - a, d - c
        den = float(_cross(u, v))
        if abs(den) <= 1e-12 * math.sqrt(_norm2(u) * _norm2(v)):
            return None
        w = c - a
        t = float(_cross(w, v)) / den
        s = float(_cross(w, u)) / den
        if not (0.0 < t < 1.0 and 0.0 < s < 1.0):
            return None
        x = a + t * u
        if min(np.hypot(*(x - q)) for q in (a, b, c, d)) <= self.tol:
            return None
        return x

    # ------------------------------------------------------------------ parts per region
    def split_parts(self) -> None:
        """Curves cut where they touch a ring and where they run along an earlier curve (a
        segment drawn twice counts once); each part given the region it lies in. The noded
        curves' vertices are kept in ``noded`` (all must be seeds, those along rings too)."""
        ring_keys = set(np.concatenate([_key(r) for r in self.rings]).tolist())
        polys = [shapely.Polygon(r.exterior, list(r.holes)) for r in self.regions]
        self.noded = np.concatenate(self.curves) if self.curves else np.zeros((0, 2))
        parts, regions = [], []
        for xy, named in zip(*self._without_repeats()):
            on = np.array([k in ring_keys for k in _key(xy).tolist()])
            closed = bool((xy[0] == xy[-1]).all())
            if closed and on.any():
                j = int(np.argmax(on))
                xy = np.vstack([xy[j:-1], xy[:j + 1]])
                on = np.r_[on[j:-1], on[:j + 1]]
            cuts = np.flatnonzero(on)
            bounds = sorted(set([0, len(xy) - 1] + cuts.tolist()))
            for s, e in zip(bounds[:-1], bounds[1:]):
                piece = xy[s:e + 1]
                if len(piece) < 2:
                    continue
                mid = shapely.points(0.5 * (piece[0] + piece[1]))
                inside = [r for r, p in enumerate(polys) if shapely.contains(p, mid)]
                if not inside:
                    continue   # along a ring (already conformal) or outside (refused at load)
                if named is not None and named not in inside:
                    raise DomainError(f"an embedded curve leaves region {named} near "
                                      f"{_fmt(piece[0])}")
                parts.append(piece)
                regions.append(inside[0])
        self.curves, self.curve_region = parts, regions

    def _without_repeats(self):
        """The curves cut into runs of segments no earlier curve (or run) has."""
        seen: set = set()
        out, named = [], []
        for xy, r in zip(self.curves, self.curve_region):
            keys = _key(xy).tolist()
            run = [0]
            for j in range(1, len(xy)):
                e = frozenset((keys[j - 1], keys[j]))
                if e in seen:
                    if len(run) > 1:
                        out.append(xy[run])
                        named.append(r)
                    run = [j]
                    continue
                seen.add(e)
                run.append(j)
            if len(run) > 1:
                out.append(xy[run])
                named.append(r)
        return out, named

    def tips(self, r: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """(tip, direction) of the free ends of region r's curves."""
        ring_keys = set(np.concatenate([_key(x) for x, rr in zip(self.rings, self.ring_region)
                                        if rr == r]).tolist())
        lines = [c for c, rr in zip(self.curves, self.curve_region) if rr == r]
        lines += [c for c, rr in self.chords if rr == r]
        degree: dict = {}
        for line in lines:
            keys = _key(line)
            for a, b in zip(keys[:-1].tolist(), keys[1:].tolist()):
                degree[a] = degree.get(a, 0) + 1
                degree[b] = degree.get(b, 0) + 1
        out = []
        for line in (c for c, rr in zip(self.curves, self.curve_region) if rr == r):
            for end, prev in ((line[-1], line[-2]), (line[0], line[1])):
                k = _key(end).tolist()[0]
                if degree.get(k, 0) == 1 and k not in ring_keys:
                    d = end - prev
                    out.append((end.copy(), d / math.hypot(*d)))
        return out

    def obstacles(self, r: int):
        """Segments (m, 2, 2) of region r's rings, curves and chords, with their line index
        in ``self._lines(r)``."""
        lines = self._lines(r)
        segs, which = [], []
        for i, (kind, idx, line) in enumerate(lines):
            nxt = np.roll(line, -1, axis=0) if kind == "ring" else line[1:]
            start = line if kind == "ring" else line[:-1]
            segs.append(np.stack([start, nxt], axis=1))
            which.append(np.stack([np.full(len(start), i), np.arange(len(start))], axis=1))
        return np.concatenate(segs), np.concatenate(which), lines

    def _lines(self, r: int):
        out = [("ring", i, x) for i, (x, rr) in enumerate(zip(self.rings, self.ring_region))
               if rr == r]
        out += [("curve", i, x) for i, (x, rr) in enumerate(zip(self.curves, self.curve_region))
                if rr == r]
        out += [("chord", i, x) for i, (x, rr) in enumerate(self.chords) if rr == r]
        return out

    def land(self, r: int, lines, which, seg: int, x: np.ndarray) -> None:
        """Insert the chord end ``x`` into segment ``seg`` of region r's ``lines`` (found by
        its ends' coordinates, so earlier insertions do not matter; a ring edge goes into
        every ring holding it)."""
        kind, _, line = lines[which[seg][0]]
        j = int(which[seg][1])
        a, b = line[j], line[(j + 1) % len(line)]
        ka, kb = _key(a)[0], _key(b)[0]
        if kind == "ring":
            self.rings = [_insert_on(ring, ka, kb, x, True) for ring in self.rings]
        elif kind == "curve":
            self.curves = [_insert_on(c, ka, kb, x, False) for c in self.curves]
        else:
            self.chords = [(_insert_on(c, ka, kb, x, False), rr) for c, rr in self.chords]


def _insert_on(line: np.ndarray, ka, kb, x: np.ndarray, closed: bool) -> np.ndarray:
    """``line`` with ``x`` inserted into its edge between the vertices of keys ka and kb."""
    keys = _key(line)
    nk = np.roll(keys, -1) if closed else np.r_[keys[1:], np.nan]
    hit = np.flatnonzero(((keys == ka) & (nk == kb)) | ((keys == kb) & (nk == ka)))
    for h in hit[::-1].tolist():
        line = np.insert(line, h + 1, x, axis=0)
    return line


def _ordered(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return (a, b) if (a[0], a[1]) <= (b[0], b[1]) else (b, a)


def _norm2(v: np.ndarray) -> float:
    return float(v @ v)


def _fmt(p) -> str:
    return f"({float(p[0]):.10g}, {float(p[1]):.10g})"


def _dedupe(xy: np.ndarray) -> np.ndarray:
    keep = np.r_[True, (np.diff(xy, axis=0) != 0).any(axis=1)]
    return xy[keep]


def _with_inserts(line: np.ndarray, per_edge: dict, closed: bool) -> np.ndarray:
    """``line`` with the points ``per_edge[j] = [(t, xy), ...]`` inserted into its edge j."""
    out = []
    for j in range(len(line)):
        out.append(line[j])
        if j in per_edge:
            for _, p in sorted(per_edge[j], key=lambda tp: tp[0]):
                out.append(p)
    return _dedupe(np.array(out))


# --------------------------------------------------------------------------- the cut


def cut(domain, constraints, size: float, chord_points=()) -> Cut:
    """The pieces of ``domain`` cut along its embedded curves (module doc) and wherever a
    boundary touches itself; ``chord_points``: indices of point constraints that get a chord
    through them instead of a pinned vertex."""
    w = _Work(domain, constraints, size, chord_points)
    w.node()
    w.split_parts()
    interior_points = _place_points(w)
    for r in range(len(domain.regions)):
        avoid = [p for _, p, pr in interior_points if pr == r]
        for _ in range(4 * len(w.curves) + 4):
            tips = w.tips(r)
            if not tips:
                break
            if not tip_chord(w, r, *tips[0], avoid=avoid):
                break
        for k, p, pr in interior_points:
            if pr == r and (k in w.chord_points or on_lines(w, r, p)):
                point_chord(w, r, p)
                w.chord_points.add(k)
        mend_pinches(w, r, avoid)
    region_type = type(domain.regions[0])
    shared = _touching.edges_in_two_regions(
        type(domain)(tuple(_regions(w, region_type))))
    pieces, owner = [], []
    for r, region in enumerate(_regions(w, region_type)):
        inner = [c for c, rr in zip(w.curves, w.curve_region) if rr == r]
        inner += [c for c, rr in w.chords if rr == r]
        rings = list(region.rings)
        if inner or any(m.any() for m in _touching.repeated_mask(rings)):
            for ext, holes in _touching.pieces(rings, size, shared, inner):
                pieces.append(region_type(ext, tuple(holes)))
                owner.append(r)
        else:
            pieces.append(region)
            owner.append(r)
    keep = [w.noded] + [c for c in w.curves] + [np.array([p]) for _, p, _ in w.points]
    keep += [c[1:-1] for c, _ in w.chords if len(c) > 2]
    keep_xy = np.concatenate(keep) if keep else np.zeros((0, 2))
    to_pin = [(k, p, pr) for k, p, pr in interior_points if k not in w.chord_points]
    return Cut(type(domain)(tuple(pieces)), np.array(owner, np.int64), keep_xy, to_pin,
               w.n_chords, len(w.chord_points))


def _regions(w: _Work, region_type):
    out, start = [], 0
    for r in range(len(w.regions)):
        n = sum(1 for rr in w.ring_region if rr == r)
        rings = w.rings[start:start + n]
        start += n
        out.append(region_type(rings[0], tuple(rings[1:])))
    return out


def _place_points(w: _Work) -> list[tuple[int, np.ndarray, int]]:
    """Point constraints on a ring or a curve become vertices of it (``keep``); the others,
    (constraint index, point, region), are pinned after meshing or get a chord."""
    polys = [shapely.Polygon(r.exterior, list(r.holes)) for r in w.regions]
    inside = []
    for k, p, named in w.points:
        done = False
        for i in range(len(w.rings)):   # every ring holding the edge (shared curves)
            done |= insert_point(w.rings, i, p, w.tol, closed=True)
        for i in range(len(w.curves)):
            done |= insert_point(w.curves, i, p, w.tol, closed=False)
        if done:
            continue
        region = named
        if region is None:
            region = next(r for r, poly in enumerate(polys)
                          if shapely.covers(poly, shapely.points(p)))
        inside.append((k, p, region))
    return inside
