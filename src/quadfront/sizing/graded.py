"""The sizing of one mesh: the field graded on a background grid, per-region caps, curvature
options, the element count estimate, and the points added on input edges where the field
varies (``subdivide``); the chamfer kernel the front's size field shares."""
from __future__ import annotations

import math
from dataclasses import dataclass, field as _dfield
from typing import Any

import numpy as np
from numba import njit

from ..errors import SizeError
from .fields import Constant, Field, Min, _bilinear, field

__all__ = ["DEFAULT_ELEMENTS_PER_TURN", "DEFAULT_GRADATION", "MIN_SIZE_DIVISOR", "Sizing",
           "check_count", "check_size", "feature_size", "resolve", "slope", "spread_sizes",
           "subdivide"]

DEFAULT_GRADATION = 1.5
"""Neighbouring elements differ in size by at most this factor (``gradation``)."""
DEFAULT_ELEMENTS_PER_TURN = 20.0
"""Boundary edges per full turn where curvature limits the size (``elements_per_turn``)."""
MIN_SIZE_DIVISOR = 8.0
"""Curvature never refines below h / MIN_SIZE_DIVISOR (lower for more elements per turn:
``Sizing.floor``)."""
RING_SLOPE = 0.35
"""Seeds along a ring grade at most this fast (neighbouring spacings within about 1.42)."""
SPATIAL_SLOPE = 0.3
"""Across rings and in the front's own size field sizes grade at most this fast, whatever the
gradation allows: at 0.4 (the default gradation's slope) fronts met in slivers on the
held-out set (random_n76: mean scaled Jacobian 0.78 -> 0.41)."""
GRID_CELLS = 2048
"""The background grid of a field has at most this many cells a side."""
_PROBE_CELLS = 256  # the first look at a callable, for its smallest size
_BLOCK = 8          # element counts: the grid summed over blocks of _BLOCK^2 cells
ENGINE_CALIBRATION = 1.12
"""The field the advancing front reads is this times the one asked: where fronts converge its
rows come out thinner than the target (a disc meshed at size h has mean sqrt(area) 0.75 h), so
interior sizes would otherwise land ~20 % below a field's (near point targets inside a square
and a plate: 0.73-0.82 of h_min without it, 0.83-0.92 with it)."""


def slope(gradation: float) -> float:
    """|grad h| bound of a gradation factor G: 2 (G - 1) / (G + 1)."""
    return 2.0 * (gradation - 1.0) / (gradation + 1.0)


@dataclass
class Sizing:
    """The element sizes of one mesh: far-field size, graded field, per-region caps, curvature.

    ``size`` is s_a, the largest size anywhere (domain units); a uniform sizing (no field, no
    per-region size) is ``size`` everywhere. ``region_size[r]`` is region r's size (its own, or
    the plain size), which the field bounds further.
    """

    size: float
    elements_per_turn: float = DEFAULT_ELEMENTS_PER_TURN
    gradation: float = DEFAULT_GRADATION
    field: Field | None = None
    region_size: np.ndarray = _dfield(default_factory=lambda: np.zeros(0))
    grid: tuple | None = None           # (x nodes, y nodes, graded sizes (ny, nx))
    h_min: float = 0.0
    core: np.ndarray = _dfield(default_factory=lambda: np.zeros(0, bool))
    """Per region: a fine spot's core (``bands.cut``), where the front reads the region's size
    everywhere instead of the graded field."""
    flat: np.ndarray = _dfield(default_factory=lambda: np.zeros((0, 2)))
    """Ring vertices no curvature rule applies to: those of the level curves ``bands.cut``
    adds (a contour's small wiggles would refine the seeds down to the floor)."""
    hold: bool = False
    """Rows hold the size where fronts converge (``mesh(hold_size=True)``,
    ``engine.front.HOLD_ROWS``)."""

    def __post_init__(self) -> None:
        self.region_size = np.asarray(self.region_size, dtype=np.float64)
        if not self.h_min:
            self.h_min = min(self.size, float(np.min(self.region_size, initial=np.inf)))

    @property
    def slope(self) -> float:
        """|grad h| of the graded field (``slope(gradation)``)."""
        return slope(self.gradation)

    @property
    def ring_slope(self) -> float:
        """|ds/dt| of the seeds along a ring: the gradation's, at most RING_SLOPE."""
        return min(self.slope, RING_SLOPE)

    @property
    def spatial_slope(self) -> float:
        """The seeds' bound across rings and the front's own size field: at most SPATIAL_SLOPE."""
        return min(self.slope, SPATIAL_SLOPE)

    @property
    def uniform(self) -> bool:
        """No field and no per-region size: ``size`` everywhere."""
        return self.grid is None and bool(np.all(self.region_size == self.size))

    def cap(self, region: int) -> float:
        """The largest size in region ``region``."""
        if region < len(self.region_size):
            return min(self.size, float(self.region_size[region]))
        return self.size

    def floor_ratio(self) -> float:
        """Curvature refines down to this times the local size h: 1/8, or pi / N for more than
        25 elements per turn (N), so that every curve of radius at least h / 2 gets its N."""
        n = self.elements_per_turn
        return min(1.0 / MIN_SIZE_DIVISOR, math.pi / n) if n > 0 else 1.0 / MIN_SIZE_DIVISOR

    @property
    def floor(self) -> float:
        """The smallest size the seeds may take anywhere."""
        return self.h_min * self.floor_ratio()

    def at(self, xy: np.ndarray, region: np.ndarray | int | None = None) -> np.ndarray:
        """The graded size at the points ``xy`` (n, 2) of ``region`` (per point, or one)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        h = np.full(len(xy), self.size)
        if self.grid is not None:
            gx, gy, g = self.grid
            h = np.minimum(h, _bilinear(gx, gy, g, xy[:, 0], xy[:, 1]))
        if region is not None and len(self.region_size):
            caps = np.append(self.region_size, np.inf)
            r = np.broadcast_to(np.asarray(region), (len(xy),))
            h = np.minimum(h, caps[np.where(r < len(self.region_size), r, -1)])
        return h

    def count(self, polygon: Any, region: int | None = None) -> float:
        """Estimated quads in ``polygon`` (a shapely polygon in domain units): the integral of
        1 / h^2 over it (h capped by region ``region``'s size)."""
        cap = self.cap(region) if region is not None else self.size
        if self.grid is None:
            return float(polygon.area) / min(cap, self.size) ** 2
        import shapely

        gx, gy, g = self.grid
        cell = gx[1] - gx[0]
        inv = 1.0 / np.minimum(g, cap) ** 2
        ny, nx = inv.shape
        by, bx = -(-ny // _BLOCK), -(-nx // _BLOCK)
        pad = np.zeros((by * _BLOCK, bx * _BLOCK))
        pad[:ny, :nx] = inv
        block = pad.reshape(by, _BLOCK, bx, _BLOCK).sum(axis=(1, 3)) * cell * cell
        cx = gx[0] + cell * (_BLOCK * np.arange(bx) + 0.5 * (_BLOCK - 1))
        cy = gy[0] + cell * (_BLOCK * np.arange(by) + 0.5 * (_BLOCK - 1))
        X, Y = np.meshgrid(cx, cy)
        shapely.prepare(polygon)
        inside = shapely.contains_xy(polygon, X, Y)
        # a polygon thinner than a block: its area at the mean density of the blocks it meets
        est = float(block[inside].sum())
        area = float(polygon.area)
        covered = inside.sum() * (_BLOCK * cell) ** 2
        if covered < 0.5 * area:
            est = max(est, area / min(cap, float(np.median(np.minimum(g, cap)))) ** 2)
        return est

    def background(self, region: int, center: np.ndarray, scale: float):
        """The graded size field of region ``region`` for the engine, in its normalised
        coordinates ((p - center) / scale), or None where it is uniform there."""
        if self.grid is None:
            return None
        cap = self.cap(region)
        if region < len(self.core) and self.core[region]:
            def flat(x: np.ndarray, y: np.ndarray) -> np.ndarray:
                return np.full(np.shape(x), cap / scale)

            flat.h_min = self.h_min / scale
            return flat

        def fn(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            gx, gy, g = self.grid
            h = _bilinear(gx, gy, g, x * scale + center[0], y * scale + center[1])
            return np.minimum(h * ENGINE_CALIBRATION, cap) / scale

        fn.h_min = self.h_min / scale
        return fn

    def for_pieces(self, owner: np.ndarray, sizes: Any = None) -> Sizing:
        """This sizing for the pieces of a split domain (``owner[p]``: the region of piece p),
        each capped by ``sizes[p]`` when that is not None."""
        caps = self.region_size[owner] if len(self.region_size) else self.region_size
        if sizes is not None:
            own = np.array([np.inf if c is None else c for c in sizes], dtype=np.float64)
            caps = np.minimum(caps, own) if len(caps) else np.minimum(self.size, own)
        return Sizing(size=self.size, elements_per_turn=self.elements_per_turn,
                      gradation=self.gradation, field=self.field, region_size=caps,
                      grid=self.grid, h_min=self.h_min, hold=self.hold)


FLAT_RISE = 1.5
"""``split_flat_edges`` halves an edge when the graded size could rise along it to more than
this times the larger of its ends' sizes."""


def split_flat_edges(rings: list, added: np.ndarray | None, sizes: np.ndarray, slope: float,
                     cap: float) -> tuple[list, np.ndarray | None]:
    """The rings ``(region, index, (n, 2))`` with midpoints added on the edges along which the
    graded size rises well above its ends' sizes, and the added flags (None if none is split).

    ``sizes`` (per ring point, the rings concatenated) are the graded seed sizes at the ring
    points, ``slope`` the gradation along a ring, ``cap`` the largest size. The seeds' sizes
    run linearly between ring points, so a long straight edge between two fine ends (a
    fillet's, a notch's) would be seeded at its ends' size all along; where the size may rise
    to min(cap, (s0 + s1 + slope L) / 2) > ``FLAT_RISE`` max(s0, s1) the edge is halved,
    and the halves again, until every piece is at most ``cap`` long. Halving depends only on
    the edge's ends and length (midpoints (a + b) / 2): both sides of a shared curve get the
    same points, bitwise."""
    out, flags, k, any_split = [], [], 0, False
    base = np.zeros(len(sizes), bool) if added is None else added
    for r, j, xy in rings:
        n = len(xy)
        s0, ad = sizes[k:k + n], base[k:k + n]
        k += n
        b = np.roll(xy, -1, axis=0)
        s1 = np.roll(s0, -1)
        length = np.linalg.norm(b - xy, axis=1)
        rise = np.minimum(cap, 0.5 * (s0 + s1 + slope * length))
        split = (rise > FLAT_RISE * np.maximum(s0, s1)) & (length > cap)
        if not split.any():
            out.append((r, j, xy))
            flags.append(ad)
            continue
        any_split = True
        pts, fl = [], []
        for i in range(n):
            pts.append(xy[i:i + 1])
            fl.append(ad[i:i + 1])
            if split[i]:
                mids = _halves(xy[i], b[i], int(math.ceil(math.log2(length[i] / cap))))
                pts.append(mids)
                fl.append(np.ones(len(mids), bool))
        out.append((r, j, np.concatenate(pts)))
        flags.append(np.concatenate(fl))
    if not any_split:
        return rings, added
    return out, np.concatenate(flags)


def _halves(a: np.ndarray, b: np.ndarray, depth: int) -> np.ndarray:
    """The 2^depth - 1 points that halving a-b ``depth`` times adds, in order from a to b."""
    if depth <= 0:
        return np.zeros((0, 2))
    m = (a + b) * 0.5
    return np.concatenate([_halves(a, m, depth - 1), m[None, :], _halves(m, b, depth - 1)])


def subdivide(rings: list, sizing: Sizing, rounds: int = 48) -> tuple[list, np.ndarray]:
    """The rings ``(region, index, (n, 2))`` with points added on their edges where the graded
    field is not linear along an edge at least half the local size long, halving such edges
    round after round; and (total,) bool over the new rings' points: added.

    The seeds' sizes run linearly between ring points, so the field is then followed along
    every edge. A split depends only on the edge's two ends (a midpoint (a + b) / 2, samples
    at the quarter points), never on its direction or region: both sides of a shared curve
    get the same points, bitwise.
    """
    xys = [xy for _, _, xy in rings]
    added = [np.zeros(len(xy), bool) for xy in xys]
    for _ in range(rounds):
        counts = np.array([len(xy) for xy in xys])
        a = np.concatenate(xys)
        nxt = np.arange(len(a)) + 1
        last = np.cumsum(counts) - 1
        nxt[last] = last - counts + 1
        b = a[nxt]
        q = [a, (a * 3.0 + b) * 0.25, (a + b) * 0.5, (b * 3.0 + a) * 0.25, b]
        h = sizing.at(np.concatenate(q)).reshape(5, -1)
        lin = [h[0], 0.75 * h[0] + 0.25 * h[4], 0.5 * h[0] + 0.5 * h[4],
               0.25 * h[0] + 0.75 * h[4], h[4]]
        m = h.min(axis=0)
        dev = np.max(np.abs(h - np.array(lin)), axis=0)
        length = np.linalg.norm(b - a, axis=1)
        split = (length > 0.5 * m) & (dev > 0.1 * m)
        if not split.any():
            break
        out, flags = [], []
        for i, (xy, ad) in enumerate(zip(xys, added)):
            sp = split[last[i] - counts[i] + 1: last[i] + 1]
            if not sp.any():
                out.append(xy)
                flags.append(ad)
                continue
            pos = np.arange(len(xy)) + np.concatenate(([0], np.cumsum(sp)[:-1]))
            new = np.empty((len(xy) + int(sp.sum()), 2))
            fl = np.ones(len(new), bool)
            new[pos], fl[pos] = xy, ad
            new[pos[sp] + 1] = (xy[sp] + np.roll(xy, -1, axis=0)[sp]) * 0.5
            out.append(new)
            flags.append(fl)
        xys, added = out, flags
    return ([(r, j, xy) for (r, j, _), xy in zip(rings, xys)],
            np.concatenate(added) if added else np.zeros(0, bool))


def resolve(size: Any, domain: Any, *, elements_per_turn: float = DEFAULT_ELEMENTS_PER_TURN,
            gradation: float = DEFAULT_GRADATION, hold_size: bool = False) -> Sizing:
    """The ``Sizing`` of ``domain`` (a ``quadfront.domain.Domain``) for ``size``: a number, a
    field spec (``field``), a list of numbers and field specs, or None (0.05 times the larger
    side of the bounding box); ``hold_size``: ``Sizing.hold``. The plain number (the smallest, in a list) is the size of the
    regions without a size of their own (``Region.size``); fields bound every region.
    Raises SizeError / OptionError."""
    from ..errors import OptionError

    try:
        gradation = float(gradation)
        elements_per_turn = float(elements_per_turn)
    except (TypeError, ValueError):
        raise OptionError("gradation and elements_per_turn must be numbers") from None
    if not (math.isfinite(gradation) and gradation > 1.0):
        raise OptionError(f"gradation must be a number above 1, got {gradation:g}")
    if not (math.isfinite(elements_per_turn) and elements_per_turn >= 0):
        raise OptionError(f"elements_per_turn must be 0 (off) or positive, "
                          f"got {elements_per_turn:g}")
    xmin, ymin, xmax, ymax = domain.bounds
    span = max(xmax - xmin, ymax - ymin)
    base, f = _base_and_field(size)
    if base is None and f is None:
        base = 0.05 * span
    own = [getattr(r, "size", None) for r in domain.regions]
    caps = np.array([c if c is not None else base if base is not None else np.inf
                     for c in own], dtype=np.float64)
    opts = dict(elements_per_turn=elements_per_turn, gradation=gradation, hold=bool(hold_size))
    if f is None:
        _check_absurd(float(caps.min()), span)
        return Sizing(size=float(caps.max()), region_size=caps, **opts)
    lo = np.array([xmin, ymin])
    bound = f.lower_bound()
    if bound is None:  # a callable: a first look for its smallest size
        cell = span / _PROBE_CELLS
        n = np.ceil(np.array([xmax - xmin, ymax - ymin]) / cell).astype(int) + 3
        bound = float(f.sample(lo - cell, cell, int(n[0]), int(n[1])).min())
    bound = min(bound, float(caps.min()))
    _check_absurd(bound, span)
    cell = max(0.5 * bound, span / GRID_CELLS)
    lo = lo - cell
    nx, ny = (int(v) for v in np.ceil(np.array([xmax - xmin, ymax - ymin]) / cell) + 3)
    h = np.minimum(f.sample(lo, cell, nx, ny), span)
    s_a = min(float(h.max()), float(caps.max()))
    caps = np.minimum(caps, s_a)
    spread_sizes(h, np.array([lo[0], lo[1], 1.0 / cell, cell, slope(gradation), s_a]),
                 np.zeros((0, 2)), np.zeros(0))
    grid = (lo[0] + cell * np.arange(nx), lo[1] + cell * np.arange(ny), h)
    h_min = min(float(h.min()), float(caps.min()))
    return Sizing(size=s_a, field=f, region_size=caps, grid=grid, h_min=h_min, **opts)


def _base_and_field(spec: Any) -> tuple[float | None, Field | None]:
    """The plain size (the smallest number of a list) and the field of a ``size`` spec."""
    if spec is None:
        return None, None
    items = list(spec) if isinstance(spec, (list, tuple)) else [spec]
    if not items:
        raise SizeError("an empty list of sizes")
    numbers, fields = [], []
    for item in items:
        f = field(item)
        (numbers.append(f.h) if isinstance(f, Constant) else fields.append(f))
    base = min(numbers) if numbers else None
    if not fields:
        return base, None
    return base, fields[0] if len(fields) == 1 else Min(tuple(fields))


def _check_absurd(h: float, span: float) -> None:
    if h < 1e-9 * span:
        raise SizeError(f"size {h:g} is absurdly small for a domain {span:g} across")


def check_size(size: Any) -> float:
    """``size`` as a positive finite float; SizeError otherwise."""
    try:
        s = float(size)
    except (TypeError, ValueError):
        raise SizeError(f"size must be a positive number, got {size!r}") from None
    if not math.isfinite(s) or s <= 0:
        raise SizeError(f"size must be a positive finite number, got {size!r}")
    return s


def check_count(estimate: float, max_elements: int, what: str) -> None:
    """Raise SizeError when ``estimate`` quads exceed ``max_elements``."""
    if estimate > max_elements:
        raise SizeError(f"{what} would give about {estimate:.1e} quads "
                        f"(limit {max_elements}); use a larger --size")


def feature_size(b, reach: float, across_arc: float = 2.5) -> np.ndarray:
    """Distance from each ring vertex of ``b`` (a ``seeding._Boundary``) to the boundary
    across the domain (inf beyond ``reach``): the local feature size of a narrow part.

    A segment counts as *across* when it lies on another ring, or when the way along the
    ring to it is more than ``across_arc`` times its distance (on a gently curving side
    the way along equals the distance).
    """
    import shapely

    xy = b.xy[b.gv]
    m = len(xy)
    nxt = b.nxt
    csum = np.cumsum(b.seglen)
    ring_start_sum = (csum - b.seglen)[b.start]
    arc = (csum - b.seglen) - ring_start_sum[b.ring_of]
    ring_len = np.add.reduceat(b.seglen, b.start)
    lfs = np.full(m, np.inf)
    if m > 2_000_000:
        return lfs
    segs = shapely.linestrings(np.stack([xy, xy[nxt]], axis=1))
    tree = shapely.STRtree(segs)
    vi, si = tree.query(shapely.points(xy), predicate="dwithin", distance=reach)
    gv = b.gv
    keep = (gv[si] != gv[vi]) & (gv[nxt[si]] != gv[vi])
    # the other region's copy of a curve this ring shares is this ring's own curve
    keep &= ~((b.other[si] == b.ring_of[vi]) & (b.ring_of[si] != b.ring_of[vi]))
    vi, si = vi[keep], si[keep]
    if not len(vi):
        return lfs
    a = xy[si]
    q = xy[nxt[si]]
    p = xy[vi]
    ab = q - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * ab - p, axis=1)
    same = b.ring_of[vi] == b.ring_of[si]
    along = np.abs(arc[si] + t * b.seglen[si] - arc[vi])
    rl = ring_len[b.ring_of[vi]]
    along = np.minimum(along, rl - along)
    across = ~same | (along > across_arc * d)
    np.minimum.at(lfs, vi[across], d[across])
    out = np.full(len(b.xy), np.inf)
    np.minimum.at(out, b.gv, lfs)
    return out[b.gv]


@njit(cache=True)
def spread_sizes(SG, SGP, pts, sz):
    """Gradation-limited size field on a grid: SG(x) = min(SG(x), min_i sz_i + g |x - p_i|,
    min_y SG(y) + g |x - y|), by chamfer sweeps (SGP: x0, y0, 1 / cell, cell, g, unused)."""
    ny, nx = SG.shape
    inv = SGP[2]
    h = SGP[3]
    g = SGP[4]
    for i in range(pts.shape[0]):
        cx = int((pts[i, 0] - SGP[0]) * inv + 0.5)
        cy = int((pts[i, 1] - SGP[1]) * inv + 0.5)
        cx = min(max(cx, 0), nx - 1)
        cy = min(max(cy, 0), ny - 1)
        if sz[i] < SG[cy, cx]:
            SG[cy, cx] = sz[i]
    d1 = g * h
    d2 = g * h * math.sqrt(2.0)
    for _rep in range(2):
        for y in range(ny):
            for x in range(nx):
                v = SG[y, x]
                if x > 0:
                    v = min(v, SG[y, x - 1] + d1)
                if y > 0:
                    v = min(v, SG[y - 1, x] + d1)
                    if x > 0:
                        v = min(v, SG[y - 1, x - 1] + d2)
                    if x < nx - 1:
                        v = min(v, SG[y - 1, x + 1] + d2)
                SG[y, x] = v
        for y in range(ny - 1, -1, -1):
            for x in range(nx - 1, -1, -1):
                v = SG[y, x]
                if x < nx - 1:
                    v = min(v, SG[y, x + 1] + d1)
                if y < ny - 1:
                    v = min(v, SG[y + 1, x] + d1)
                    if x < nx - 1:
                        v = min(v, SG[y + 1, x + 1] + d2)
                    if x > 0:
                        v = min(v, SG[y + 1, x - 1] + d2)
                SG[y, x] = v
