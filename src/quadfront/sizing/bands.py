"""Regions cut along level curves of the size field where the boundary alone cannot give the
sizes asked inside.

An advancing front only coarsens as it advances: its rows copy the spacing of the front they
start from, closures remove edges, nothing adds them where the field asks for finer elements
than the boundary has (a refinement around a point in the middle of a plate). So where the
graded field h is finer than what the boundary seeds could spread, ``h * DEFICIT <
min_boundary(h(p) + g |x - p|)``, the region is cut along closed level curves of h (levels
h_min * 1.4 * 2^k): every fine spot gets fronts of its own, starting at its size, and each
band between two curves spans sizes within a factor 2. A curve is kept only where it closes
inside one region, at least 2 of its sizes from the region's boundary and 1.5 of the coarser
size from the next curve, and encloses a place of the deficit; the cuts are interior curves
of the mesh, not shared curves (its pieces map back to the user's regions).
"""
from __future__ import annotations

import numpy as np

__all__ = ["cut"]

DEFICIT = 1.3
"""A node needs a cut when the boundary could spread no finer than this times its size."""
FIRST_LEVEL = 1.4
"""The innermost curve is at this times the field's smallest size in the region."""
CLEARANCE = 1.5
"""A curve stays at least this many of the coarser size from the next curve."""
BOUNDARY_CLEARANCE = 2.0
"""A curve stays at least this many of its sizes from the region's boundary (room for the
fronts of both sides to meet)."""
CORE_SIZE, ROUND_CORE = 1.1, 0.3
"""A fine spot's core (inside the innermost curve) is seeded at (CORE_SIZE + ROUND_CORE q)
times the smallest size inside it (q^2), q = 4 pi area / perimeter^2 its roundness (1 a disc):
the rows of a round core converge both ways and come out finer than its seeds (near a point
in a square: 0.78 h_min at 1.1, 0.92 at 1.4), those of an elongated one across only (along a
polyline: 1.19 h_min at 1.4, 0.94 at 1.1). Inside a core the front reads that size
everywhere, not the graded field (``Sizing.core``): rows started at the core's seeds keep
their height to the middle. The curves are seeded by the field alone (``Sizing.flat``: no
curvature rule, no boundary-tolerance pins). Near the points of the held-out distance sweep
(experiments/distance_sweep.py) the quads are 0.87-1.09 h_min on all 37 domains."""
FALLBACK_LEVELS = (1.3, 1.2)
"""Where no curve of the regular levels fits around a fine spot (a point in a stroke about 6
of its sizes wide), curves at these times the field's smallest size are tried, the coarsest
that fits: nearer the spot, so further from the boundary."""
LEVEL_RATIO = 2.0
"""Consecutive curves are at sizes this factor apart."""


def cut(domain, owner: np.ndarray, sizing) -> tuple[object, np.ndarray, np.ndarray,
                                                     np.ndarray]:
    """``(pieces, owner, core, flat)``: ``domain``'s regions cut along the level curves of
    ``sizing``'s graded field that the fronts need (see the module docstring), the entry of
    ``owner`` (the user's region) of every piece, whether each piece is a fine spot's core
    (``Sizing.core``), and the (k, 2) vertices of the curves (``Sizing.flat``: no curvature
    rule there, they are not geometry). Unchanged (no cores, no vertices) where no curve is
    needed."""
    import contourpy
    import shapely

    from .graded import spread_sizes

    if sizing.grid is None:
        return domain, owner, np.zeros(len(owner), bool), np.zeros((0, 2))
    gx, gy, G = sizing.grid
    cell = float(gx[1] - gx[0])
    deficit = _deficit(domain, sizing, cell, spread_sizes)
    if not deficit.any():
        return domain, owner, np.zeros(len(owner), bool), np.zeros((0, 2))
    dj, di = np.nonzero(deficit)
    need = np.stack([gx[di], gy[dj]], axis=1)[:: max(1, len(di) // 200_000)]
    polys = [r.to_shapely() for r in domain.regions]
    tree = shapely.STRtree(polys)
    gen = contourpy.contour_generator(gx, gy, G, line_type="Separate")
    curves: dict[int, list] = {}
    first = FIRST_LEVEL * float(G.min())
    levels = [first * LEVEL_RATIO ** k
              for k in range(int(np.log(sizing.size / first) / np.log(LEVEL_RATIO)) + 1)]

    def find(levels, regions=None):
        for level in levels:
            for line in gen.lines(level):
                if len(line) < 4 or not np.array_equal(line[0], line[-1]):
                    continue
                ring = shapely.simplify(shapely.LinearRing(line[:-1]), 0.02 * level)
                poly = shapely.Polygon(ring)
                if not poly.is_valid or poly.area < 8 * level * level:
                    continue
                for r in tree.query(poly, predicate="within").tolist():
                    if regions is not None and r not in regions:
                        continue
                    if (shapely.distance(ring, polys[r].boundary) >= BOUNDARY_CLEARANCE * level
                            and shapely.contains_xy(poly, need[:, 0], need[:, 1]).any()):
                        curves.setdefault(r, []).append((poly, level))

    find(levels)
    # a fine spot in a part narrower than the first curve needs (a stroke of a glyph): the
    # finer FALLBACK_LEVELS, in the regions with a deficit and no curve
    bare = {r for r in range(len(polys)) if r not in curves
            and shapely.contains_xy(polys[r], need[:, 0], need[:, 1]).any()}
    for f in FALLBACK_LEVELS:  # the coarsest that fits
        if bare:
            find([f * float(G.min())], bare)
            bare -= set(curves)
    if not curves:
        return domain, owner, np.zeros(len(owner), bool), np.zeros((0, 2))
    regions, new_owner, core, flat = [], [], [], [np.zeros((0, 2))]
    for r, region in enumerate(domain.regions):
        if r in curves:
            kept = _spaced(curves[r])
            pieces, cores = _pieces(polys[r], kept, region, sizing)
            flat += [np.asarray(c.exterior.coords)[:-1] for c in kept]
        else:
            pieces, cores = [region], [False]
        regions += pieces
        core += cores
        new_owner += [owner[r]] * len(pieces)
    return (type(domain)(tuple(regions)), np.array(new_owner, np.int64),
            np.array(core, bool), np.concatenate(flat))


def _deficit(domain, sizing, cell: float, spread) -> np.ndarray:
    """(ny, nx) bool: grid nodes whose size the boundary seeds could not spread to."""
    gx, gy, G = sizing.grid
    pts = []
    for region in domain.regions:
        for ring in region.rings:
            b = np.roll(ring, -1, axis=0)
            n = np.maximum(np.ceil(np.linalg.norm(b - ring, axis=1) / cell), 1).astype(int)
            t = np.concatenate([np.arange(k) / k for k in n.tolist()])
            i = np.repeat(np.arange(len(ring)), n)
            pts.append(ring[i] + t[:, None] * (b[i] - ring[i]))
    p = np.concatenate(pts)
    reach = np.full(G.shape, np.inf)
    spread(reach, np.array([gx[0], gy[0], 1.0 / cell, cell, sizing.slope, 0.0]), p,
           sizing.at(p))
    return G * DEFICIT < reach


def _spaced(found: list) -> list:
    """The curves (polygon, level), finest first, without one closer than CLEARANCE of the
    coarser's size to a curve already kept."""
    import shapely

    kept: list = []
    for poly, level in sorted(found, key=lambda c: c[1]):
        if all(shapely.distance(poly.exterior, k.exterior) >= CLEARANCE * max(level, lv)
               for k, lv in kept):
            kept.append((poly, level))
    return [p for p, _ in kept]


def _pieces(region_poly, curves: list, region, sizing) -> tuple[list, list]:
    """The region cut by nested closed curves (disjoint, inside it, clear of its holes): the
    part inside each curve but outside the curves directly inside it, and the rest; Regions
    built from the same ring arrays on both sides of every curve. An innermost piece (a fine
    spot's core) gets the size CORE_SIZE times the field's smallest inside it. And per piece:
    whether it is such a core."""
    import shapely

    order = sorted(range(len(curves)), key=lambda i: -curves[i].area)
    parent: dict[int, int | None] = {}
    for a, i in enumerate(order):
        parent[i] = next((j for j in reversed(order[:a]) if curves[j].contains(curves[i])),
                         None)
    rings = [_ccw(np.asarray(c.exterior.coords)[:-1]) for c in curves]
    hole_of: dict[int, int | None] = {}
    for h, hole in enumerate(region.holes):
        hp = shapely.Polygon(hole)
        inside = [i for i in range(len(curves)) if curves[i].contains(hp)]
        hole_of[h] = min(inside, key=lambda i: curves[i].area) if inside else None
    out, cores = [], []
    for i in [None, *range(len(curves))]:
        ext = region.exterior if i is None else rings[i]
        holes = [rings[c][::-1] for c in range(len(curves)) if parent[c] == i]
        holes += [hole for h, hole in enumerate(region.holes) if hole_of[h] == i]
        core = None
        if i is not None and not any(parent[c] == i for c in range(len(curves))):
            gx, gy, G = sizing.grid
            x0, y0, x1, y1 = curves[i].bounds
            ii = slice(*np.searchsorted(gx, [x0, x1]))
            jj = slice(*np.searchsorted(gy, [y0, y1]))
            X, Y = np.meshgrid(gx[ii], gy[jj])
            inside = shapely.contains_xy(curves[i], X, Y)
            if inside.any():
                round_ = 4 * np.pi * curves[i].area / curves[i].length ** 2
                core = (CORE_SIZE + ROUND_CORE * round_ ** 2) * float(G[jj, ii][inside].min())
        out.append(type(region)(ext, tuple(holes), core))
        cores.append(core is not None)
    return out, cores


def _ccw(ring: np.ndarray) -> np.ndarray:
    x, y = ring[:, 0], ring[:, 1]
    area = np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)
    return ring if area > 0 else ring[::-1].copy()
