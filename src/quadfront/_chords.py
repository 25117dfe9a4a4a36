"""Chords in a region being cut along embedded curves (`quadfront._cuts`): rays, landing, cost.

`tip_chord` joins a free tip of a curve to the nearest geometry: rays from the tip, continuing
the curve and turned by up to `MAX_TURN`, each to its first hit; the one kept costs least by
its turn, its length against the element size (a chord shorter than one element forces
smaller ones; `LENGTH_COST` per element beyond), the angle at which it lands (a sharp wedge
makes a sharp quad), and how close it runs past other geometry (`GRAZE`). It lands inside an
edge (a new vertex there, in every line holding that edge) or on a vertex within `_SNAP`
element sizes when the way there is clear. `point_chord` cuts a straight chord through a
point, both ways; `mend_pinches` adds the chords a face still needs when a curve leaves it on
both sides (a cut from a hole to the exterior). They work on `_cuts._Work`: its rings, curves
and chords per region (``obstacles``, ``land``).
"""
from __future__ import annotations

import math

import numpy as np
import shapely

from quadfront import _touching
from quadfront.geometry import coordinate_keys as _key

__all__ = ["MAX_TURN", "mend_pinches", "on_lines", "point_chord", "tip_chord"]

MAX_TURN = math.radians(120.0)
"""A tip chord turns by at most this from the direction of the curve's last segment."""
_TURN_STEP = math.radians(10.0)
GRAZE = 1.0
"""A chord passing other geometry closer than this many element sizes costs more (thin
strips between the chord and what it runs along), as the inverse square of the distance
(as a chord shorter than an element does: a tip or a point close to a ring gets the short
chord across, whose small elements grade away, rather than a sliver strip along it)."""
LENGTH_COST = 0.05
"""A chord's cost grows by this per element size of its length (long chords make long thin
pieces; on 90 seeded cases of ``bench embed`` 0 to 0.1, and GRAZE 0.5 to 1.5, measured
within 0.001 of each other's mean scaled Jacobian)."""
_SNAP = 0.5
"""A chord landing within this many element sizes of a vertex may land on the vertex."""


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _first_hit(origin, d, segs, tree, length, skip_tol):
    """(distance, segment, parameter u on it) of the first segment the ray from ``origin`` in
    direction ``d`` (unit) meets beyond ``skip_tol``; None if it meets none within length."""
    ray = shapely.linestrings([origin, origin + length * d])
    idx = tree.query(ray, predicate="intersects")
    if not len(idx):
        return None
    a, b = segs[idx, 0], segs[idx, 1]
    e = b - a
    den = _cross(np.broadcast_to(d, e.shape), e)
    w = a - origin
    ok = np.abs(den) > 1e-12 * np.hypot(*e.T)
    den = np.where(ok, den, 1.0)
    t = _cross(w, e) / den
    u = _cross(w, np.broadcast_to(d, e.shape)) / den
    ok &= (t > skip_tol) & (u >= -1e-12) & (u <= 1 + 1e-12)
    if not ok.any():
        return None
    k = int(np.argmin(np.where(ok, t, np.inf)))
    return float(t[k]), int(idx[k]), float(np.clip(u[k], 0.0, 1.0))


def _wedge_sine(d, segs, vertex_segs):
    """Sine of the sharpest angle (capped at 90 degrees) between direction -d arriving and
    the segments ``vertex_segs`` at the landing point."""
    best = 1.0
    for s in vertex_segs:
        e = segs[s, 1] - segs[s, 0]
        best = min(best, abs(float(_cross(d, e))) / math.hypot(*e))
    return best


class _Chooser:
    """Chords from one point of region r: rays, their landing and cost."""

    def __init__(self, work, r: int, avoid=()):
        self.work, self.r = work, r
        self.avoid = shapely.points(np.array(avoid).reshape(-1, 2)) if len(avoid) else None
        self.segs, self.which, self.lines = work.obstacles(r)
        self.tree = shapely.STRtree(shapely.linestrings(self.segs))
        self.size = work.size
        self.length = 4.0 * work.span

    def ray(self, origin, d):
        """(cost without the turn, landing point, segment or None at a vertex, vertex segs)."""
        hit = _first_hit(origin, d, self.segs, self.tree, self.length, self.work.tol)
        if hit is None:
            return None
        t, s, u = hit
        a, b = self.segs[s]
        elen = math.hypot(*(b - a))
        options = []
        x = origin + t * d
        if u * elen > self.work.tol and (1 - u) * elen > self.work.tol:
            near = min(u, 1 - u) * elen
            pen = 1.0 + 2.0 * max(0.0, 1.0 - near / self.size)
            options.append((pen * self._cost(origin, x, d, [s]), x, s))
        for end, dist in ((a, u * elen), (b, (1 - u) * elen)):
            if dist <= max(_SNAP * self.size, self.work.tol):
                dv = end - origin
                lv = math.hypot(*dv)
                if lv <= self.work.tol:
                    continue
                dv = dv / lv
                again = _first_hit(origin, dv, self.segs, self.tree, self.length, self.work.tol)
                if again is None or abs(again[0] - lv) > 1e-6 * lv:
                    continue
                at = self._segments_at(end)
                options.append((self._cost(origin, end, dv, at), end.copy(), None))
        if not options:
            return None
        return min(options, key=lambda o: o[0])

    def _segments_at(self, p):
        near = self.tree.query(shapely.points(p), predicate="dwithin", distance=self.work.tol)
        return near.tolist()

    def _cost(self, origin, x, d, landing_segs):
        length = math.hypot(*(x - origin))
        short = 1.0 if length >= self.size else (self.size / max(length, 1e-12)) ** 2
        land = 1.0 / max(_wedge_sine(d, self.segs, landing_segs), 1e-3) ** 2
        # from the origin on (geometry near it but not at the landing leaves a sliver there),
        # short of the landing point (the wedge there is the landing term's)
        trim = min(0.25 * self.size, 0.25 * length)
        graze = self._graze(origin, x - trim * d,
                            set(landing_segs) | set(self._segments_at(origin)))
        near = GRAZE * self.size
        close = 1.0 if graze >= near else (near / max(graze, 1e-4 * self.size)) ** 2
        return short * land * close * (1.0 + LENGTH_COST * length / self.size)

    def _graze(self, p, q, landing_segs) -> float:
        """Distance from segment p-q to the obstacles other than the landing ones."""
        seg = shapely.linestrings([p, q])
        near = self.tree.query(seg, predicate="dwithin", distance=GRAZE * self.size)
        near = [k for k in near.tolist() if k not in landing_segs]
        d = math.inf
        if near:
            d = float(shapely.distance(seg, shapely.linestrings(self.segs[near])).min())
        if self.avoid is not None:   # points to pin: a chord close by leaves no vertex free
            d = min(d, float(shapely.distance(seg, self.avoid).min()))
        return d

    def commit(self, pts: list[np.ndarray], landings) -> None:
        """Add the chord through ``pts`` and insert its landings."""
        for x, s in landings:
            if s is not None:
                self.work.land(self.r, self.lines, self.which, s, x)
        self.work.chords.append((np.array(pts), self.r))
        self.work.n_chords += 1


def tip_chord(work, r: int, tip: np.ndarray, d: np.ndarray, avoid=()) -> bool:
    """Join the free tip to the geometry of region r by the cheapest chord (module doc),
    keeping clear of the points ``avoid`` (k, 2) if it can."""
    ch = _Chooser(work, r, avoid)
    best = None
    n = int(MAX_TURN / _TURN_STEP)
    for k in range(-n, n + 1):
        theta = k * _TURN_STEP
        c, s = math.cos(theta), math.sin(theta)
        dk = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
        got = ch.ray(tip, dk)
        if got is None:
            continue
        cost = got[0] * (1.0 + (theta / (math.pi / 3)) ** 2)
        if best is None or cost < best[0]:
            best = (cost, got[1], got[2])
    if best is None:
        return False
    ch.commit([tip, best[1]], [(best[1], best[2])])
    return True


def mend_pinches(work, r: int, avoid=()) -> None:
    """Chords across every face of region r whose boundary passes a vertex twice (a curve
    from one ring to another leaves its face on both sides): from the part of the cycle
    between the two passes to the rest, clear of the pinch vertex (`_touching` does the
    same for touching rings, but cannot land on curves)."""
    for _ in range(4 * (len(work.curves) + len(work.rings)) + 8):
        rings = [x for x, rr in zip(work.rings, work.ring_region) if rr == r]
        inner = [c for c, rr in zip(work.curves, work.curve_region) if rr == r]
        inner += [c for c, rr in work.chords if rr == r]
        if not inner:
            return
        g = _touching._Graph(rings, inner)
        pinched = [c for c in g.faces.values() if _touching._pinch(c) is not None]
        if not pinched:
            return
        # a chord off the curves the face holds on both sides, else one landing on them (a
        # spiral: each such chord moves the pinch along it)
        if not (_pinch_chord(work, r, g, pinched[0], avoid, True) or
                _pinch_chord(work, r, g, pinched[0], avoid, False)):
            return


def _pinch_chord(work, r: int, g, cyc: list[int], avoid, off_bridges: bool) -> bool:
    i, j, v = _touching._pinch(cyc)
    sub_a = cyc[i:j] + [v]
    sub_b = cyc[j:] + cyc[:i] + [v]
    ka = {frozenset(e) for e in zip(sub_a[:-1], sub_a[1:])}
    kb = {frozenset(e) for e in zip(sub_b[:-1], sub_b[1:])} - ka
    # a chord from or to a curve the face holds on both sides (a bridge) leaves it a bridge
    seen: set = set()
    bridge = {e for e in (frozenset(p) for p in zip(cyc, cyc[1:] + cyc[:1]))
              if e in seen or seen.add(e)}
    if off_bridges:
        if not (ka - bridge and kb - bridge):
            return False
        ka, kb = ka - bridge, kb - bridge
    ch = _Chooser(work, r, avoid)
    keys = _key(ch.segs.reshape(-1, 2)).reshape(-1, 2)
    gkey = _key(g.xy)
    index = {k: n for n, k in enumerate(gkey.tolist())}
    seg_ends = [(index.get(a), index.get(b)) for a, b in keys.tolist()]
    seg_of = {frozenset(e): n for n, e in enumerate(seg_ends)}
    pv = g.xy[v]
    best = None
    for a, b in zip(sub_a[:-1], sub_a[1:]):
        sa = seg_of.get(frozenset((a, b)))
        if sa is None or frozenset((a, b)) not in ka:
            continue
        p, q = g.xy[a], g.xy[b]
        e = q - p
        length = math.hypot(*e)
        normal = np.array([-e[1], e[0]]) / length   # the face lies on the left
        k = int(min(max(1, length / work.size), 10))
        for t in np.arange(1, k + 1) / (k + 1):
            origin = p + t * e
            for turn in np.radians([-60, -30, 0, 30, 60]):
                c, s = math.cos(turn), math.sin(turn)
                d = np.array([c * normal[0] - s * normal[1], s * normal[0] + c * normal[1]])
                hit = _first_hit(origin, d, ch.segs, ch.tree, ch.length, work.tol)
                if hit is None or frozenset(seg_ends[hit[1]]) not in kb:
                    continue
                got = ch.ray(origin, d)
                if got is None:
                    continue
                clear = min(math.hypot(*(origin - pv)), math.hypot(*(got[1] - pv)))
                cost = got[0] * (1.0 + 2.0 * max(0.0, 1.0 - clear / (1.5 * work.size)))
                if best is None or cost < best[0]:
                    best = (cost, origin, sa, got[1], got[2])
    if best is None:
        return False
    _, origin, sa, x, s = best
    ch.commit([origin, x], [(origin, sa), (x, s)])
    return True


def point_chord(work, r: int, p: np.ndarray) -> bool:
    """A straight chord through the point p of region r, both ways to the first geometry (p
    made a vertex of a curve or chord it lies on instead)."""
    if on_lines(work, r, p):
        return True
    ch = _Chooser(work, r)
    best = None
    for k in range(18):
        theta = k * math.pi / 18
        dk = np.array([math.cos(theta), math.sin(theta)])
        one, two = ch.ray(p, dk), ch.ray(p, -dk)
        if one is None or two is None:
            continue
        cost = one[0] * two[0]
        if best is None or cost < best[0]:
            best = (cost, one, two)
    if best is None:
        return False
    _, one, two = best
    ch.commit([one[1], p, two[1]], [(one[1], one[2]), (two[1], two[2])])
    return True


def on_lines(w, r: int, p: np.ndarray) -> bool:
    """Make p a vertex of the curve or chord of region r it lies on; whether it does."""
    done = False
    for i in range(len(w.curves)):
        if w.curve_region[i] == r:
            done |= insert_point(w.curves, i, p, w.tol, closed=False)
    lines = [c for c, _ in w.chords]
    for i in range(len(lines)):
        if w.chords[i][1] == r:
            done |= insert_point(lines, i, p, w.tol, closed=False)
    w.chords = [(line, rr) for line, (_, rr) in zip(lines, w.chords)]
    return done


def insert_point(lines: list[np.ndarray], i: int, p: np.ndarray, tol: float, closed: bool
                  ) -> bool:
    """Make p a vertex of ``lines[i]`` if it lies on it; whether it does."""
    line = lines[i]
    if (_key(line) == _key(p)[0]).any():
        return True
    a = line
    b = np.roll(line, -1, axis=0) if closed else np.vstack([line[1:], line[-1:]])
    ab = b - a
    ll = np.maximum((ab * ab).sum(axis=1), 1e-300)
    t = ((p - a) * ab).sum(axis=1) / ll
    foot = a + np.clip(t, 0, 1)[:, None] * ab
    d = np.hypot(*(p - foot).T)
    hit = np.flatnonzero((d <= tol) & (t > 0) & (t < 1))
    if not len(hit):
        return False
    lines[i] = np.insert(line, int(hit[0]) + 1, p, axis=0)
    return True
