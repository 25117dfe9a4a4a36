"""Benchmark suites: seeded generators of held-out domains and the throughput domains.

`heldout` is a varied set of domains no policy was tuned on: thin slots, acute wedges, sharp
stars, a spiral channel, a digitized coastline with islands, regions sharing curved edges, a
three-element airfoil in a box, glyph outlines, random polygons made the paper's way, and
plain shapes (annuli, L/T/U, a gear, a circle), some scaled (1e-3 .. 1e4) and offset. Every
case is built from formulas and a `numpy.random.Generator` seeded from ``(seed, case name)``,
so the same seed gives bitwise the same domains, independently of the order of the cases.

Sizes follow ``size = sqrt(area / n)`` with ``n`` the intended number of quads (a few hundred
to a few thousand), so each case meshes in well under a second or two.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon, box
from shapely.geometry.base import BaseGeometry

from quadfront.domain import Domain, load
from quadfront.shapes import circle, gear

__all__ = [
    "SUITES",
    "Case",
    "Suite",
    "heldout",
    "heldout_names",
    "random_polygon",
    "small_domain",
    "speed_domain",
    "tiny_domain",
]

Ring = np.ndarray
"""An open ring, (n, 2) float64."""

_UNIT = box(0.0, 0.0, 1.0, 1.0)
_REJECTION_BATCH = 256


@dataclass(frozen=True)
class Case:
    """One benchmark domain: a name, the loaded domain, the element size, descriptive tags."""

    name: str
    domain: Domain
    size: float
    tags: tuple[str, ...] = ()


# --------------------------------------------------------------------------- shape helpers


def _rect(x0: float, y0: float, x1: float, y1: float) -> Ring:
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=np.float64)


def _rotate(points: np.ndarray, angle: float, about: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    p = np.asarray(points, dtype=np.float64) - np.asarray(about)
    return np.column_stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]]) + about


def _place(domain: Domain, scale: float = 1.0, offset: Sequence[float] = (0.0, 0.0)) -> Domain:
    """The domain scaled about the origin, then translated; shared vertices stay shared.

    Every region's rings go through the same arithmetic, so vertices that were bitwise equal
    stay bitwise equal.
    """
    off = np.asarray(offset, dtype=np.float64)
    return load([[ring * scale + off for ring in region.rings] for region in domain.regions])


def _size_for(domain: Domain, quads: float) -> float:
    """The element size giving about ``quads`` quads on ``domain`` (area / size**2)."""
    return math.sqrt(domain.area / quads)


def _rng(seed: int, name: str) -> np.random.Generator:
    """A generator for one case, independent of the other cases and of their order."""
    return np.random.default_rng([seed, zlib.crc32(name.encode())])


# --------------------------------------------------------------------------- families


def slot(width: float, depth: float = 0.7, bent: bool = False) -> Domain:
    """The rectangle [0, 2] x [0, 1] with a slot of ``width`` cut down from the top edge.

    ``bent``: the slot turns right at the bottom and runs 0.5 along the x axis (an L slot).
    """
    x0, x1 = 0.8 - 0.5 * width, 0.8 + 0.5 * width
    y_bottom = 1.0 - depth
    if not bent:
        ring = [(0, 0), (2, 0), (2, 1), (x1, 1), (x1, y_bottom), (x0, y_bottom), (x0, 1), (0, 1)]
    else:
        x_end = x1 + 0.5
        ring = [
            (0, 0), (2, 0), (2, 1), (x1, 1), (x1, y_bottom + width), (x_end, y_bottom + width),
            (x_end, y_bottom), (x0, y_bottom), (x0, 1), (0, 1),
        ]
    return load(np.asarray(ring, dtype=np.float64))


def slot_hole(width: float, length: float = 1.2, angle_deg: float = 20.0) -> Domain:
    """The rectangle [0, 2] x [0, 1] with a closed thin slot (a rotated rectangle) as a hole."""
    half = np.array([(-length, -width), (length, -width), (length, width), (-length, width)]) / 2
    hole = _rotate(half, math.radians(angle_deg)) + (1.0, 0.5)
    return load([_rect(0.0, 0.0, 2.0, 1.0), hole[::-1]])


def sector(angle_deg: float, radius: float = 1.0, arc_segments: int | None = None) -> Domain:
    """A circular sector with its tip at the origin: one corner of ``angle_deg``."""
    a = math.radians(angle_deg)
    n = arc_segments or max(4, math.ceil(angle_deg / 2.0))
    t = np.linspace(0.0, a, n + 1)
    arc = np.column_stack([radius * np.cos(t), radius * np.sin(t)])
    return load(np.vstack([[(0.0, 0.0)], arc]))


def isosceles(tip_deg: float, height: float = 1.0) -> Domain:
    """An isosceles triangle with apex angle ``tip_deg`` (two base corners near 90 degrees)."""
    half = height * math.tan(math.radians(tip_deg) / 2.0)
    return load(np.array([(0.0, 0.0), (height, -half), (height, half)]))


def star(points: int, r_outer: float, r_inner: float | np.ndarray,
         r_tip: float | np.ndarray | None = None) -> Domain:
    """A star polygon: ``points`` tips alternating with inner vertices (radii may vary per tip)."""
    r_in = np.broadcast_to(np.asarray(r_inner, dtype=np.float64), (points,))
    r_out = np.broadcast_to(np.asarray(r_outer if r_tip is None else r_tip, dtype=np.float64),
                            (points,))
    t = np.pi / 2 + np.pi * np.arange(2 * points) / points
    r = np.empty(2 * points)
    r[0::2], r[1::2] = r_out, r_in
    return load(np.column_stack([r * np.cos(t), r * np.sin(t)]))


def spiral(turns: float = 3.0, width: float = 0.1, wall: float = 0.05, r0: float = 0.15,
           per_turn: int = 96) -> Domain:
    """An Archimedean spiral channel of ``width`` between walls ``wall`` thick."""
    pitch = (width + wall) / (2.0 * np.pi)
    t = np.linspace(0.0, 2.0 * np.pi * turns, int(per_turn * turns) + 1)
    inner = r0 + pitch * t
    outer = inner + width
    a = np.column_stack([outer * np.cos(t), outer * np.sin(t)])
    b = np.column_stack([inner * np.cos(t), inner * np.sin(t)])
    return load(np.vstack([a, b[::-1]]))


def _noisy_blob(rng: np.random.Generator, center: Sequence[float], radius: float, n: int,
                modes: int, roughness: float, amplitude: float) -> Ring:
    """A star-shaped ring r(t) = radius * exp(fractal noise): always simple, CCW."""
    k = np.arange(1, modes + 1)
    amp = amplitude * k ** (-roughness) * rng.standard_normal(modes)
    phase = rng.uniform(0.0, 2.0 * np.pi, modes)
    t = 2.0 * np.pi * np.arange(n) / n
    log_r = (amp[:, None] * np.cos(k[:, None] * t[None, :] + phase[:, None])).sum(axis=0)
    r = radius * np.exp(log_r)
    return np.column_stack([center[0] + r * np.cos(t), center[1] + r * np.sin(t)])


def coastline(rng: np.random.Generator, vertices: int = 1200, islands: int = 4,
              roughness: float = 1.1, amplitude: float = 0.25) -> Domain:
    """A digitized 'coastline': a fractal-noise polygon of many vertices with a few islands.

    The noise has 300 modes with amplitudes ~ k**-roughness: the lower ``roughness``, the
    more of the vertices are corners (boundary turns above 30 degrees) the mesh must keep.
    """
    coast = _noisy_blob(rng, (0.0, 0.0), 1.0, vertices, modes=300, roughness=roughness,
                        amplitude=amplitude)
    land = Polygon(coast)
    inner = land.buffer(-0.12)
    holes: list[Polygon] = []
    x0, y0, x1, y1 = inner.bounds
    tries = 0
    while len(holes) < islands and tries < 10_000:
        tries += 1
        c = rng.uniform((x0, y0), (x1, y1))
        radius = rng.uniform(0.04, 0.1)
        isle = Polygon(_noisy_blob(rng, c, radius, 96, modes=24, roughness=roughness + 0.1,
                                   amplitude=0.2))
        if not isle.is_valid or not inner.contains(isle):
            continue
        if any(isle.distance(h) < 0.08 for h in holes):
            continue
        holes.append(isle)
    return load([coast, *[np.asarray(h.exterior.coords)[:-1] for h in holes]])


def disc_sectors(rng: np.random.Generator, sectors: int = 3, core: float = 0.0,
                 n_circle: int = 144, bend: float = 1.2, n_spoke: int = 24) -> Domain:
    """The unit disc split into ``sectors`` regions by curved spokes (each region shares them).

    ``core`` > 0: the spokes start on a central disc of that radius, itself one more region.
    Spoke k runs from radius ``core`` to 1 at angle ``theta_k + bend * (r - 1)``; its ends are
    vertices of the circles, so the arcs and spokes share vertices bitwise.
    """
    outer = circle((0.0, 0.0), 1.0, n_circle)
    step = n_circle // sectors
    jitter = rng.integers(-step // 6, step // 6 + 1, size=sectors)
    ends = (np.arange(sectors) * step + jitter) % n_circle
    n_core = n_circle // 2 if core > 0 else 0
    inner = circle((0.0, 0.0), core, n_core) if core > 0 else None
    spokes = []
    starts = []
    for e in ends:
        theta_end = 2.0 * np.pi * e / n_circle
        r = np.linspace(core, 1.0, n_spoke + 1)
        theta = theta_end + bend * (r - 1.0)
        spoke = np.column_stack([r * np.cos(theta), r * np.sin(theta)])
        spoke[-1] = outer[e]
        if inner is not None:
            # snap the start to the nearest core vertex (its angle moves by < half a segment)
            j = round((theta[0] % (2.0 * np.pi)) / (2.0 * np.pi) * n_core) % n_core
            spoke[0] = inner[j]
            starts.append(j)
        else:
            spoke[0] = (0.0, 0.0)
        spokes.append(spoke)
    regions = []
    for k in range(sectors):
        a, b = ends[k], ends[(k + 1) % sectors]
        arc_ids = np.arange(a, a + ((b - a) % n_circle) + 1) % n_circle
        ring = [spokes[k][:-1], outer[arc_ids], spokes[(k + 1) % sectors][::-1][1:]]
        if inner is not None:
            sa, sb = starts[k], starts[(k + 1) % sectors]
            # back along the core circle, clockwise from the next spoke's start to this one's
            back = (sb - np.arange(((sb - sa) % n_core) + 1)) % n_core
            ring[2] = spokes[(k + 1) % sectors][::-1][1:-1]
            ring.append(inner[back][:-1])
        regions.append([np.vstack(ring)])
    if inner is not None:
        regions.append([inner])
    return load(regions)


def rect_sines(n: int = 81) -> Domain:
    """The rectangle [0, 3] x [0, 1.5] split into three regions by two sine curves."""
    x = np.linspace(0.0, 3.0, n)
    low = np.column_stack([x, 0.5 + 0.12 * np.sin(2.0 * np.pi * x / 3.0)])
    high = np.column_stack([x, 1.0 + 0.15 * np.sin(2.0 * np.pi * x / 1.5 + 0.7)])
    bottom = np.vstack([[(0.0, 0.0), (3.0, 0.0)], low[::-1]])
    middle = np.vstack([low, high[::-1]])
    top = np.vstack([high, [(3.0, 1.5), (0.0, 1.5)]])
    return load([[bottom], [middle], [top]])


def naca4(code: str, n: int = 60) -> Ring:
    """A NACA 4-digit airfoil of chord 1, leading edge at the origin, closed trailing edge.

    Cosine spacing (fine at both edges); the ring starts at the trailing edge, runs over the
    upper surface to the leading edge and back along the lower one (counter-clockwise).
    """
    m, p, t = int(code[0]) / 100.0, int(code[1]) / 10.0, int(code[2:]) / 100.0
    beta = np.linspace(0.0, np.pi, n + 1)
    x = 0.5 * (1.0 - np.cos(beta))
    yt = 5.0 * t * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3
                    - 0.1036 * x**4)
    if m > 0:
        fwd = x < p
        yc = np.where(fwd, m / p**2 * (2 * p * x - x**2),
                      m / (1 - p) ** 2 * (1 - 2 * p + 2 * p * x - x**2))
        dyc = np.where(fwd, 2 * m / p**2 * (p - x), 2 * m / (1 - p) ** 2 * (p - x))
    else:
        yc = dyc = np.zeros_like(x)
    th = np.arctan(dyc)
    upper = np.column_stack([x - yt * np.sin(th), yc + yt * np.cos(th)])
    lower = np.column_stack([x + yt * np.sin(th), yc - yt * np.cos(th)])
    return np.vstack([upper[::-1], lower[1:-1]])


def _element(code: str, chord: float, deflection_deg: float, le: Sequence[float],
             n: int) -> Ring:
    """An airfoil of ``chord`` with its leading edge at ``le``, trailing edge turned down."""
    return _rotate(naca4(code, n) * chord, -math.radians(deflection_deg)) + np.asarray(le)


def three_element_airfoil(n: int = 80) -> Domain:
    """A box with a slat, a cambered main element and a deflected flap cut out (exterior flow)."""
    main = _element("2412", 1.0, 0.0, (0.0, 0.0), n)
    slat = _element("4412", 0.16, -28.0, (-0.165, -0.08), n // 2)
    flap = _element("4412", 0.32, 25.0, (0.92, -0.035), n // 2)
    box = _rect(-0.7, -0.9, 1.9, 0.7)
    return load([box, main[::-1], slat[::-1], flap[::-1]])


def glyphs(text: str, resolution: float = 0.01) -> Domain:
    """The outline of ``text`` in DejaVu Sans (font size 1), one region per glyph part."""
    from quadfront.examples.make_examples import text as text_domain

    return text_domain(text, resolution=resolution)


def _orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Sign of the turn p -> q -> r (broadcasting over leading axes)."""
    return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                   - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))


def _crossing_any(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """For each segment a[t]-b[t] (t rows), whether it meets any segment c[s]-d[s] (touching counts)."""
    a, b = a[:, None, :], b[:, None, :]
    c, d = c[None, :, :], d[None, :, :]
    hit = (_orient(a, b, c) != _orient(a, b, d)) & (_orient(c, d, a) != _orient(c, d, b))
    return hit.any(axis=1)


def _visible(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> BaseGeometry:
    """The part of the unit square seen from ``q`` past the segments a[i]-b[i].

    Each segment's shadow is the region behind it in the cone from ``q``, closed by an arc of
    radius 3 about ``q`` (beyond the square wherever ``q`` is inside it).
    """
    if len(a) == 0:
        return _UNIT
    ang_a = np.arctan2(*(a - q).T[::-1])
    ang_b = np.arctan2(*(b - q).T[::-1])
    turn = (ang_a - ang_b + np.pi) % (2.0 * np.pi) - np.pi
    ang = ang_b[None, :] + np.linspace(0.0, 1.0, 9)[:, None] * turn[None, :]
    arc = q + 3.0 * np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (9, segments, 2)
    shadows = shapely.polygons(np.concatenate([a[None], b[None], arc]).transpose(1, 0, 2))
    return _UNIT.difference(shapely.union_all(shapely.make_valid(shadows)))


def _uniform_in(rng: np.random.Generator, region: BaseGeometry, count: int) -> np.ndarray:
    """``count`` points uniformly distributed in a polygonal region (by its triangulation)."""
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(region))
    area = shapely.area(tris)
    corners = shapely.get_coordinates(tris).reshape(len(tris), 4, 2)[:, :3]
    pick = corners[rng.choice(len(tris), size=count, p=area / area.sum())]
    u, v = rng.random((2, count, 1))
    flip = (u + v) > 1.0
    u, v = np.where(flip, 1.0 - u, u), np.where(flip, 1.0 - v, v)
    return pick[:, 0] + u * (pick[:, 1] - pick[:, 0]) + v * (pick[:, 2] - pick[:, 0])


def _angle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The unsigned angle a-b-c in degrees, in [0, 180] (broadcasting)."""
    u, v = a - b, c - b
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    return np.degrees(np.abs(np.arctan2(cross, (u * v).sum(axis=-1))))


def random_polygon(rng: np.random.Generator, n: int, min_angle: float = 0.01) -> Ring:
    """``n`` random points in the unit square joined in order without crossing segments.

    The paper's training-boundary recipe (section 3.1: sample points, connect them in order,
    check each new segment against the existing edges), with every prefix kept closable:
    point k is uniform over the points p of the square for which neither pts[k-1] -> p nor
    the closing p -> pts[0] crosses an existing edge: drawn by rejection while that is
    cheap, else from the computed visible region (rejection alone stalls beyond ~50
    points). Corners can be slivers far below one degree, but not below ``min_angle``
    degrees (nor reflex within it of 360): those are spikes float64 cannot resolve.
    """
    if n < 3:
        raise ValueError(f"a polygon needs at least 3 points, got {n}")
    pts = np.empty((n, 2))
    pts[0] = rng.random(2)
    for k in range(1, n):
        m = max(k - 2, 0)

        def feasible(p: np.ndarray, k: int = k, m: int = m) -> np.ndarray:
            # edges pts[i] -> pts[i+1], i < k - 1 (the one ending at pts[k-1] is adjacent);
            # the closing edge p -> pts[0] is adjacent to the edge pts[0] -> pts[1]
            ok = ~_crossing_any(np.broadcast_to(pts[k - 1], p.shape), p, pts[:m], pts[1 : m + 1])
            if k >= 2:
                ok &= ~_crossing_any(p, np.broadcast_to(pts[0], p.shape), pts[1 : k - 1],
                                     pts[2:k])
                ok &= _angle(pts[k - 2], pts[k - 1], p) > min_angle
                ok &= _angle(pts[k - 1], p, pts[0]) > min_angle
                ok &= _angle(p, pts[0], pts[1]) > min_angle
            return ok

        # Plain rejection first (cheap while the feasible region is large), then sampling of
        # the computed region: both give a point uniform over the feasible set.
        cand = rng.random((_REJECTION_BATCH, 2))
        good = np.flatnonzero(feasible(cand))
        if len(good) == 0:
            region = _visible(pts[k - 1], pts[:m], pts[1 : m + 1])
            if k >= 2:
                region = region.intersection(_visible(pts[0], pts[1 : k - 1], pts[2:k]))
            # the region's boundary is rounded: recheck each sample exactly
            cand = _uniform_in(rng, region, _REJECTION_BATCH)
            good = np.flatnonzero(feasible(cand))
            if len(good) == 0:
                raise RuntimeError(f"no valid point {k} of a {n}-point random polygon")
        pts[k] = cand[good[0]]
    return pts


def annulus(r_in: float, r_out: float = 1.0, offset: Sequence[float] = (0.0, 0.0),
            n: int = 96) -> Domain:
    """A disc of radius ``r_out`` with a hole of radius ``r_in`` centred at ``offset``."""
    return load([circle((0.0, 0.0), r_out, n), circle(offset, r_in, max(24, int(n * r_in)),
                                                        clockwise=True)])


def letter_shape(kind: str) -> Domain:
    """L, T or U shapes of unit bars on a 3 x 3 grid (width 1)."""
    rings = {
        "L": [(0, 0), (3, 0), (3, 1), (1, 1), (1, 3), (0, 3)],
        "T": [(1, 0), (2, 0), (2, 2), (3, 2), (3, 3), (0, 3), (0, 2), (1, 2)],
        "U": [(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)],
    }
    return load(np.asarray(rings[kind], dtype=np.float64))


def plate_with_holes(width: float = 2.0, height: float = 1.0) -> Domain:
    """A rectangular plate with seven circular holes of different radii."""
    holes = [((0.3, 0.3), 0.12), ((0.35, 0.72), 0.1), ((0.75, 0.5), 0.2), ((1.2, 0.25), 0.1),
             ((1.25, 0.72), 0.15), ((1.7, 0.45), 0.18), ((1.72, 0.85), 0.06)]
    rings = [_rect(0.0, 0.0, width, height)]
    rings += [circle(c, r, max(32, int(400 * r)), clockwise=True) for c, r in holes]
    return load(rings)


# --------------------------------------------------------------------------- suites


@dataclass(frozen=True)
class _Spec:
    """How to build one case: ``build(rng)`` gives the domain; size from ``quads`` or fixed."""

    name: str
    build: Callable[[np.random.Generator], Domain]
    quads: float = 0.0
    tags: tuple[str, ...] = ()
    size: float | None = None

    def case(self, seed: int) -> Case:
        domain = self.build(_rng(seed, self.name))
        return Case(self.name, domain, self.size or _size_for(domain, self.quads), self.tags)


def _random_case(n: int, scale: float = 1.0, offset: Sequence[float] = (0.0, 0.0)
                 ) -> Callable[[np.random.Generator], Domain]:
    def build(rng: np.random.Generator) -> Domain:
        return _place(load(random_polygon(rng, n)), scale, offset)

    return build


_SLOT_SIZE = 0.04
"""The slots' element size: slot widths are multiples of it."""


def _heldout_specs() -> list[_Spec]:
    h = _SLOT_SIZE
    specs = [
        _Spec("l_shape", lambda rng: letter_shape("L"), 700, ("letter",)),
        _Spec("t_shape", lambda rng: letter_shape("T"), 700, ("letter",)),
        _Spec("circle", lambda rng: _place(load(circle((0.0, 0.0), 1.0, 128)), 1e4, (2e4, -3e4)),
              1200, ("circle", "curved", "scaled", "offset")),
        _Spec("u_shape", lambda rng: _place(letter_shape("U"), 1e3, (1e5, 1e5)), 900,
              ("letter", "scaled", "offset")),
        _Spec("annulus", lambda rng: annulus(0.5), 1200, ("annulus", "holes", "curved")),
        _Spec("annulus_eccentric", lambda rng: annulus(0.45, offset=(0.4, 0.1)), 1500,
              ("annulus", "holes", "curved", "thin")),
        _Spec("gear_28", lambda rng: gear(holes=5), 2500, ("gear", "holes")),
    ]
    specs += [_Spec(f"slot_w{k:g}h", lambda rng, k=k: slot(k * h), tags=("slot", "thin"), size=h)
              for k in (1.5, 2.0, 3.0)]
    specs += [
        _Spec("slot_bent_w2h", lambda rng: slot(2 * h, depth=0.6, bent=True),
              tags=("slot", "thin"), size=h),
        _Spec("slot_hole_w2h", lambda rng: slot_hole(2 * h), tags=("slot", "thin", "holes"),
              size=h),
    ]
    specs += [_Spec(f"sector_{a:g}deg", lambda rng, a=a: sector(a), 800, ("acute", "wedge"))
              for a in (10.0, 15.0, 25.0)]
    specs += [
        _Spec("triangle_12deg", lambda rng: isosceles(12.0), 700, ("acute", "wedge")),
        _Spec("star5", lambda rng: _place(star(5, 1.0, 0.25), 1e-2, (3.0, -2.0)), 1000,
              ("star", "acute", "scaled", "offset")),
        _Spec("star8_sharp", lambda rng: star(8, 1.0, 0.3), 1200, ("star", "acute")),
        _Spec("star9_random",
              lambda rng: star(9, 1.0, rng.uniform(0.25, 0.45, 9), rng.uniform(0.8, 1.2, 9)),
              1200, ("star", "acute", "random")),
    ]
    for n in (4, 8, 12, 20, 32, 50, 76, 100):
        if n == 20:
            specs.append(_Spec(f"random_n{n}", _random_case(n, 1e3, (-2e3, 5e2)), 600 + 12 * n,
                               ("random", "scaled", "offset")))
        else:
            specs.append(_Spec(f"random_n{n}", _random_case(n), 600 + 12 * n, ("random",)))
    specs += [
        _Spec("disc_3_sectors", lambda rng: disc_sectors(rng, 3), 1500,
              ("multi-region", "curved")),
        _Spec("disc_4_sectors_core", lambda rng: disc_sectors(rng, 4, core=0.35), 2000,
              ("multi-region", "curved")),
        _Spec("rect_2_sines", lambda rng: rect_sines(), 2000, ("multi-region", "curved")),
        _Spec("glyph_8", lambda rng: glyphs("8"), 800, ("glyph", "holes")),
        _Spec("glyph_B", lambda rng: _place(glyphs("B"), 1e-3), 800,
              ("glyph", "holes", "scaled")),
        _Spec("glyph_amp", lambda rng: glyphs("&"), 900, ("glyph", "holes")),
        _Spec("glyph_R2", lambda rng: glyphs("R2"), 1200, ("glyph", "holes", "multi-region")),
        _Spec("spiral_channel", lambda rng: spiral(), tags=("channel", "thin", "curved"),
              size=0.025),
        _Spec("coastline",
              lambda rng: _place(coastline(rng, roughness=1.5, amplitude=0.3), 1e4, (4.5e5, 5.2e6)),
              600,
              ("coastline", "holes", "many-vertices", "scaled", "offset")),
        _Spec("airfoil_3_element", lambda rng: three_element_airfoil(),
              tags=("exterior", "holes", "curved"), size=0.03),
    ]
    return specs


def heldout_names() -> list[str]:
    """Names of the held-out cases, in suite order (plain shapes first); builds nothing."""
    return [spec.name for spec in _heldout_specs()]


def heldout(seed: int = 12345, names: Collection[str] | None = None) -> list[Case]:
    """The held-out benchmark set (37 cases), deterministic in ``seed``.

    ``names``: build only these cases (suite order is kept); an unknown name is a ValueError.
    Each case draws from its own generator seeded by ``(seed, name)``, so a subset is
    bitwise the same as in the full set.
    """
    specs = _heldout_specs()
    if names is not None:
        unknown = sorted(set(names) - {spec.name for spec in specs})
        if unknown:
            raise ValueError(f"no held-out case named {', '.join(unknown)}")
        specs = [spec for spec in specs if spec.name in set(names)]
    return [spec.case(seed) for spec in specs]


@dataclass(frozen=True)
class Suite:
    """A named benchmark set: its case names (cheap) and a builder of a subset of cases."""

    names: Callable[[], list[str]]
    cases: Callable[..., list[Case]]
    """``cases(seed=..., names=...)``"""


SUITES: dict[str, Suite] = {"heldout": Suite(heldout_names, heldout)}
"""Suite name -> Suite."""

_PLATE_QUAD_DENSITY = 1.07
"""quads * size**2 / area of the rules policy on `plate_with_holes` (1.07 at 100k quads, 1.15
at 1k: the curved hole boundaries are seeded finer)."""


def speed_domain(target_quads: int = 100_000) -> tuple[Domain, float]:
    """(domain, size) for the throughput benchmark: a plate with seven holes, ~target quads."""
    dom = plate_with_holes()
    return dom, math.sqrt(_PLATE_QUAD_DENSITY * dom.area / target_quads)


def small_domain(target_quads: int = 1000) -> tuple[Domain, float]:
    """(domain, size) of about ``target_quads`` quads: the plate with holes at a coarser size."""
    return speed_domain(target_quads)


def tiny_domain() -> tuple[Domain, float]:
    """(domain, size) of a few dozen quads: a square with a hole, for warm-up calls."""
    return load([_rect(0.0, 0.0, 1.0, 1.0), circle((0.5, 0.5), 0.2, 16, clockwise=True)]), 0.2
