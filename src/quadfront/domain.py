"""Planar domains: regions with holes, shared curves; loading, cleaning and validation.

`load` turns any supported input into a cleaned, validated `Domain`:

- rings are stored open (first != last), exteriors counter-clockwise, holes clockwise;
- duplicate consecutive points and interior points of straight runs are dropped, except
  points that are also vertices of another region (junctions of shared curves);
- regions sharing boundary pieces carry bitwise identical vertices on both sides: vertices
  closer than the snapping tolerance are merged and a vertex of one region lying on an edge
  of another is inserted into that edge.

Every tolerance is relative to the size of the domain (or of the ring), never absolute, and
never finer than the float resolution of the coordinates, so offsets of 1e7 and domains
1e-6 across behave like the unit square. Sources are read by `quadfront._sources`, shared
curves made bitwise identical by `quadfront._shared_curves`.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from shapely.errors import GEOSException
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from quadfront._shared_curves import node_across_regions, snap_across_regions
from quadfront._touching import check_touches, node_touches, repeated_mask
from quadfront._sources import Raw, parse
from quadfront.embed import resolve
from quadfront.errors import DomainError
from quadfront.geometry import polygon_area

__all__ = [
    "COLLINEAR_TURN",
    "DUPLICATE_RTOL",
    "OVERLAP_RTOL",
    "SNAP_RTOL",
    "Domain",
    "DomainLike",
    "Region",
    "corner_angles",
    "load",
    "min_corner_angle",
    "unit_frame",
]

DUPLICATE_RTOL = 1e-12
"""Consecutive points closer than this times the ring's bbox diagonal are duplicates."""
SNAP_RTOL = 1e-10
"""Vertices of different regions closer than this times the domain's bbox diagonal are merged,
and a vertex this close to another region's edge is inserted into it."""
COLLINEAR_TURN = 1e-9
"""A vertex whose boundary turns by less than this (radians) is an interior point of a straight run."""
OVERLAP_RTOL = 1e-9
"""Regions overlap when their common area exceeds this times the smaller region's area."""
ZERO_AREA_RTOL = 1e-12
"""A ring encloses no area when its points lie within this relative thickness of one line."""

_EPS = np.finfo(np.float64).eps

_GEOS_LOCATION_RE = re.compile(r"\[\s*([^\s\]]+)\s+([^\s\]]+)")


def _readonly(a: Any) -> np.ndarray:
    """A private, read-only float64 (n, 2) copy of `a`."""
    arr = np.array(a, dtype=np.float64, copy=True)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise DomainError(f"a ring must be an (n, 2) array of coordinates, got shape {arr.shape}")
    arr = np.ascontiguousarray(arr)
    arr.setflags(write=False)
    return arr


def unit_frame(bounds: Sequence[float]) -> tuple[np.ndarray, float]:
    """``(center, scale)`` of the unit frame of the box ``bounds = (xmin, ymin, xmax, ymax)``.

    ``(x - center) / scale`` centres the box at 0 with its larger side 1 (the coordinates the
    engine works in, and `Domain.normalized`); ``center + scale * x`` maps back. The scale is
    0 for a box of zero size.
    """
    xmin, ymin, xmax, ymax = bounds
    center = np.array([0.5 * (xmin + xmax), 0.5 * (ymin + ymax)])
    return center, float(max(xmax - xmin, ymax - ymin))


@dataclass(frozen=True, eq=False)
class Region:
    """One region: a counter-clockwise exterior ring and clockwise holes, all open rings;
    ``size`` the element size asked inside it (a GeoJSON feature's ``size`` property), if any."""

    exterior: np.ndarray
    holes: tuple[np.ndarray, ...] = ()
    size: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "exterior", _readonly(self.exterior))
        object.__setattr__(self, "holes", tuple(_readonly(h) for h in self.holes))

    @property
    def rings(self) -> tuple[np.ndarray, ...]:
        """The exterior followed by the holes."""
        return (self.exterior, *self.holes)

    @property
    def area(self) -> float:
        """Area of the exterior minus the holes."""
        return polygon_area(self.exterior, centred=True) + sum(
            polygon_area(h, centred=True) for h in self.holes)

    def to_shapely(self) -> Polygon:
        """This region as a shapely Polygon."""
        return Polygon(self.exterior, [h for h in self.holes])


@dataclass(frozen=True, eq=False)
class Domain:
    """One or more regions; regions may share boundary curves (meshed conformally).

    Build it with `load`, which cleans and validates; the constructor only stores.
    `frame` is set on a domain made by `normalized()`: the `(center, scale)` that maps it
    back to the domain it was made from (see `denormalize`). `units` is the length unit a
    drawing declares (DXF ``$INSUNITS``, e.g. "millimeters"; "px" for SVG), else None.
    `constraints`: the embedded points and curves the mesh conforms to (`quadfront.embed`).
    """

    regions: tuple[Region, ...]
    frame: tuple[np.ndarray, float] | None = field(default=None, repr=False)
    units: str | None = field(default=None, repr=False)
    constraints: tuple = field(default=(), repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "regions", tuple(self.regions))

    @classmethod
    def from_rings(cls, exterior: Any, *holes: Any) -> Domain:
        """One-region domain from an exterior ring and holes, each a list of (x, y); cleaned."""
        return load([exterior, *holes])

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of all regions."""
        pts = np.concatenate([r.exterior for r in self.regions])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    @property
    def area(self) -> float:
        """Total area of all regions (holes excluded)."""
        return float(sum(r.area for r in self.regions))

    @property
    def n_vertices(self) -> int:
        """Number of stored vertices; a vertex shared by several rings counts once per ring."""
        return sum(len(a) for _, _, a in self.rings())

    def rings(self) -> list[tuple[int, int, np.ndarray]]:
        """Every ring as (region_index, ring_index, array); ring_index 0 is the exterior."""
        return [(i, k, a) for i, r in enumerate(self.regions) for k, a in enumerate(r.rings)]

    def normalized(self) -> tuple[Domain, np.ndarray, float]:
        """(domain, center, scale) with coordinates (p - center) / scale.

        center is the bbox center and scale the larger bbox side, so the result fits in
        [-0.5, 0.5]^2 with its larger side exactly 1.0. Shared vertices stay bitwise shared.
        """
        center, scale = unit_frame(self.bounds)

        def fwd(a: np.ndarray) -> np.ndarray:
            return (a - center) / scale

        regions = tuple(
            Region(fwd(r.exterior), tuple(fwd(h) for h in r.holes),
                   None if r.size is None else r.size / scale) for r in self.regions
        )
        embedded = tuple(c.moved(fwd(c.xy)) for c in self.constraints)
        return Domain(regions, frame=(center.copy(), scale), constraints=embedded), center, scale

    def denormalize(
        self, points: Any, center: Any | None = None, scale: float | None = None
    ) -> np.ndarray:
        """Map points back: center + scale * points.

        Without center/scale, uses this domain's `frame` (set by `normalized()`), so
        `dn, c, s = d.normalized(); dn.denormalize(p)` gives points in d's coordinates.
        """
        if center is None or scale is None:
            if self.frame is None:
                raise ValueError("this domain was not made by normalized(); pass center and scale")
            center, scale = self.frame
        return np.asarray(center, dtype=np.float64) + float(scale) * np.asarray(
            points, dtype=np.float64
        )

    def to_shapely(self) -> Polygon | MultiPolygon:
        """A Polygon for one region, else a MultiPolygon of the regions.

        A MultiPolygon whose members share edges is not 'valid' in the OGC sense; use it for
        areas, plotting and point queries, and iterate `.geoms` for per-region work.
        """
        polys = [r.to_shapely() for r in self.regions]
        return polys[0] if len(polys) == 1 else MultiPolygon(polys)

    def to_geojson(self) -> dict:
        """A GeoJSON FeatureCollection, one Polygon feature per region (closed rings), then the
        embedded constraints."""

        def ring(a: np.ndarray) -> list:
            return np.vstack([a, a[:1]]).tolist()

        features = [
            {
                "type": "Feature",
                "properties": {"region": i} if r.size is None else {"region": i, "size": r.size},
                "geometry": {"type": "Polygon", "coordinates": [ring(a) for a in r.rings]},
            }
            for i, r in enumerate(self.regions)
        ] + [c.to_geojson() for c in self.constraints]
        return {"type": "FeatureCollection", "features": features}


DomainLike = str | os.PathLike | dict | BaseGeometry | Domain | Sequence | np.ndarray


def corner_angles(ring: np.ndarray) -> np.ndarray:
    """Angle (degrees, in (0, 360)) on the left of the ring at each vertex of an open ring.

    For stored rings (exterior CCW, holes CW) the left is the region's interior.
    """
    a = np.asarray(ring, dtype=np.float64)
    e_in = a - np.roll(a, 1, axis=0)
    e_out = np.roll(a, -1, axis=0) - a
    cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
    dot = (e_in * e_out).sum(axis=1)
    return 180.0 - np.degrees(np.arctan2(cross, dot))


def min_corner_angle(domain: Domain) -> float:
    """The sharpest interior corner angle (degrees) over all vertices of all regions."""
    return float(min(corner_angles(a).min() for _, _, a in domain.rings()))


# --------------------------------------------------------------------------- loading


def load(src: DomainLike) -> Domain:
    """Read, clean and validate a domain.

    src: a path (.geojson/.json GeoJSON, .wkt WKT, .dxf / .svg drawings through the optional
    extra quadfront[cad]; other extensions are sniffed), a GeoJSON
    dict (Polygon, MultiPolygon, GeometryCollection, Feature, FeatureCollection: every
    polygon is one region), a WKT or GeoJSON string, a shapely Polygon / MultiPolygon /
    GeometryCollection, a Domain (returned as is), or coordinates: a list of (x, y) (one
    exterior ring), a list of rings [exterior, hole, ...], or a list of such polygons
    (one region each). Raises DomainError naming the ring and a point.
    """
    if isinstance(src, Domain):
        return src
    raw = parse(src)
    dom = _build(raw)
    units = getattr(raw, "units", None)  # a drawing's declared units (quadfront.drawings)
    # point and line features: embedded constraints, checked to lie in their regions
    embedded = resolve(getattr(raw, "constraints", ()), dom.regions)
    return dom if units is None and not embedded else Domain(dom.regions, units=units,
                                                             constraints=embedded)


# --------------------------------------------------------------------------- cleaning


def _ring_name(label: str, k: int) -> str:
    return f"ring 0 (exterior) of {label}" if k == 0 else f"ring {k} (hole {k - 1}) of {label}"


def _fmt(p: Any) -> str:
    return f"({float(p[0]):.10g}, {float(p[1]):.10g})"


def _coordinates(obj: Any, name: str) -> np.ndarray:
    """The ring as a finite float64 (n, 2) array (extra ordinates such as z dropped)."""
    if isinstance(obj, (str, bytes)) or not isinstance(obj, (list, tuple, np.ndarray)):
        raise DomainError(f"{name} is not a list of (x, y) coordinates")
    if len(obj) == 0:
        raise DomainError(f"{name} has no points")
    if not isinstance(obj, np.ndarray) and any(
        isinstance(c, bool) for p in obj if isinstance(p, (list, tuple)) for c in p
    ):
        _explain_bad_coordinates(obj, name)  # numpy would silently read True as 1
    try:
        arr = np.asarray(obj)
    except (ValueError, TypeError):
        arr = None
    if arr is None or arr.ndim != 2 or arr.dtype.kind not in "iuf" or arr.shape[1] < 2:
        _explain_bad_coordinates(obj, name)
        arr = np.array([[p[0], p[1]] for p in obj], dtype=np.float64)  # mixed (x, y) and (x, y, z)
    arr = arr[:, :2].astype(np.float64) + 0.0  # + 0.0 turns -0.0 into 0.0 (bitwise keys)
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise DomainError(f"{name} has a non-finite coordinate {_fmt(arr[i])} at vertex {i}")
    return arr


def _explain_bad_coordinates(obj: Any, name: str) -> None:
    """Raise a DomainError at the first vertex that is not a numeric (x, y); else return."""
    for i, p in enumerate(obj):
        if isinstance(p, (str, bytes)) or not isinstance(p, (list, tuple, np.ndarray)):
            raise DomainError(f"{name}: vertex {i} is not an (x, y) pair: {_short(p)}")
        if len(p) < 2:
            raise DomainError(f"{name}: vertex {i} has {len(p)} coordinate(s), expected (x, y)")
        for c in p:
            if isinstance(c, (bool, np.bool_)) or not isinstance(
                c, (int, float, np.integer, np.floating)
            ):
                raise DomainError(f"{name} has a non-numeric coordinate {_short(c)} at vertex {i}")


def _short(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."


def _is_collinear(a: np.ndarray) -> bool:
    """True if all points lie on one line, up to ZERO_AREA_RTOL of the ring's size."""
    c = a - a.mean(axis=0)
    _, sv, _ = np.linalg.svd(c, full_matrices=False)
    return bool(sv[-1] <= ZERO_AREA_RTOL * max(sv[0], np.finfo(np.float64).tiny))


def _diag(a: np.ndarray) -> float:
    return float(np.hypot(*(a.max(axis=0) - a.min(axis=0))))


def _drop_duplicates(a: np.ndarray, tol: float) -> np.ndarray:
    """Drop the closing point(s) and consecutive points within tol of their predecessor."""
    step = np.hypot(*np.diff(a, axis=0).T)
    a = a[np.concatenate([[True], step > tol])]
    while len(a) > 1 and np.hypot(*(a[-1] - a[0])) <= tol:
        a = a[:-1]
    return a


def _drop_collinear(a: np.ndarray, keep: np.ndarray | None) -> np.ndarray:
    """Drop interior points of straight runs (turn < COLLINEAR_TURN), except where keep is True.

    Each pass removes every other point of each straight run and re-measures, so decisions
    are always made on the actual neighbours and long runs go in O(log n) passes.
    """
    while len(a) > 3:
        e_in = a - np.roll(a, 1, axis=0)
        e_out = np.roll(a, -1, axis=0) - a
        cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        dot = (e_in * e_out).sum(axis=1)
        lengths = np.hypot(*e_in.T) * np.hypot(*e_out.T)
        cand = (dot > 0) & (np.abs(cross) <= math.sin(COLLINEAR_TURN) * lengths)
        if keep is not None:
            cand &= ~keep
        if not cand.any() or cand.all():
            break
        shift = int(np.argmin(cand))  # a non-candidate goes first, so runs do not wrap
        c = np.roll(cand, -shift)
        idx = np.arange(len(c))
        run_start = np.maximum.accumulate(np.where(~c, idx, 0))
        remove = np.roll(c & ((idx - run_start) % 2 == 1), shift)
        a = a[~remove]
        if keep is not None:
            keep = keep[~remove]
    return a


def _build(raw: Raw) -> Domain:
    labels = [item[0] for item in raw]
    rings: list[np.ndarray] = []
    owner_list: list[int] = []
    names: list[str] = []
    ring_index: list[int] = []
    for r, (label, ring_objs, *_) in enumerate(raw):
        if not isinstance(ring_objs, (list, tuple, np.ndarray)) or len(ring_objs) == 0:
            raise DomainError(f"{label} is not a non-empty list of rings [exterior, hole, ...]")
        for k, obj in enumerate(ring_objs):
            name = _ring_name(label, k)
            rings.append(_coordinates(obj, name))
            owner_list.append(r)
            names.append(name)
            ring_index.append(k)
    owner = np.array(owner_list)

    all_pts = np.concatenate(rings)
    max_abs = float(np.abs(all_pts).max())
    lo, hi = all_pts.min(axis=0), all_pts.max(axis=0)
    snap_tol = max(SNAP_RTOL * float(np.hypot(*(hi - lo))), 16 * _EPS * max_abs)

    for n, a in enumerate(rings):
        ring_abs = float(np.abs(a).max())
        a = _drop_duplicates(a, max(DUPLICATE_RTOL * _diag(a), 4 * _EPS * ring_abs))
        if len(a) < 3:
            raise DomainError(f"{names[n]} has fewer than three distinct points near {_fmt(a[0])}")
        if _is_collinear(a):
            raise DomainError(
                f"{names[n]} encloses zero area (its points are collinear) near {_fmt(a[0])}"
            )
        rings[n] = a

    if len(raw) > 1:
        rings = snap_across_regions(rings, owner, snap_tol)
        rings = node_across_regions(rings, owner, snap_tol)
    # rings touching each other or themselves (OGC-valid at single points) meet at a vertex
    # of both, bitwise the same; such vertices (and those of shared curves) are kept
    rings = node_touches(rings, owner, snap_tol)
    rings = [_drop_duplicates(a, 0.0) for a in rings]
    keep: list[np.ndarray | None] = list(repeated_mask(rings))

    for n, a in enumerate(rings):
        a = _drop_collinear(a, keep[n])
        if len(a) < 3:
            raise DomainError(
                f"{names[n]} encloses zero area (its points are collinear) near {_fmt(a[0])}"
            )
        area = polygon_area(a, centred=True)
        if (area < 0) == (ring_index[n] == 0):
            a = np.roll(a[::-1], 1, axis=0)  # reversed, same first vertex
        rings[n] = a

    _validate(rings, owner, names, labels, snap_tol)

    sizes = [item[2] if len(item) > 2 else None for item in raw]
    regions = [
        Region(rings[idx[0]], tuple(rings[h] for h in idx[1:]), sizes[r])
        for r, idx in enumerate(_ring_groups(owner))
    ]
    return Domain(tuple(regions))


def _ring_groups(owner: np.ndarray) -> list[np.ndarray]:
    """Indices of each region's rings (rings are listed region by region, exterior first)."""
    return np.split(np.arange(len(owner)), np.flatnonzero(np.diff(owner)) + 1)


# --------------------------------------------------------------------------- validation


def _location(reason: str, fallback: np.ndarray) -> str:
    m = _GEOS_LOCATION_RE.search(reason)
    if m:
        try:
            return _fmt((float(m.group(1)), float(m.group(2))))
        except ValueError:
            pass
    return _fmt(fallback)


def _first_point(geom: BaseGeometry, fallback: np.ndarray) -> str:
    coords = shapely.get_coordinates(geom)
    return _fmt(coords[0] if len(coords) else fallback)


def _validate(
    rings: list[np.ndarray],
    owner: np.ndarray,
    names: list[str],
    labels: list[str],
    tol: float,
) -> None:
    """Raise DomainError for self-intersections, bad holes and overlapping regions."""
    linear = shapely.linearrings(
        np.concatenate(rings), indices=np.repeat(np.arange(len(rings)), [len(a) for a in rings])
    )
    ring_polys = shapely.polygons(linear)
    valid = shapely.is_valid(ring_polys)
    for n in np.flatnonzero(~valid).tolist():
        reason = shapely.is_valid_reason(ring_polys[n])
        where = _location(reason, rings[n][0])
        if reason.startswith("Ring Self-intersection"):
            _check_self_touch(rings[n], linear[n], names[n])
            ring_polys[n] = shapely.make_valid(ring_polys[n])
            continue
        if reason.startswith("Self-intersection"):
            raise DomainError(f"{names[n]} crosses itself near {where}")
        raise DomainError(f"{names[n]} is invalid ({reason.split('[')[0]}) near {where}")

    region_polys = []
    for idx in _ring_groups(owner):
        shell, holes = int(idx[0]), idx[1:]
        if len(holes):
            shapely.prepare(linear[shell])
            shapely.prepare(ring_polys[shell])
            meets = shapely.intersects(linear[shell], linear[holes])
            inside = shapely.contains_properly(ring_polys[shell], ring_polys[holes])
            shapely.destroy_prepared(linear[shell])
            shapely.destroy_prepared(ring_polys[shell])
            for h in holes[meets | ~inside]:
                _check_hole_in_shell(int(shell), int(h), rings, ring_polys, linear, names)
        if len(holes) > 1:
            hole_polys = ring_polys[holes]
            hi, hj = shapely.STRtree(hole_polys).query(hole_polys, predicate="intersects")
            for a, b in zip(hi.tolist(), hj.tolist()):
                if a < b:
                    _check_hole_pair(holes[a], holes[b], rings, ring_polys, linear, names)
        check_touches([rings[k] for k in idx], [names[k] for k in idx])
        poly = Polygon(rings[shell], [rings[h] for h in holes])
        region_polys.append(poly if shapely.is_valid(poly) else shapely.make_valid(poly))

    if len(region_polys) < 2:
        return
    polys = np.array(region_polys, dtype=object)
    areas = shapely.area(polys)
    pi, pj = shapely.STRtree(polys).query(polys, predicate="intersects")
    for a, b in zip(pi.tolist(), pj.tolist()):
        if a >= b:
            continue
        if shapely.relate(polys[a], polys[b])[0] != "2":  # interiors meet in no area at all
            continue
        try:
            inter = shapely.intersection(polys[a], polys[b])
        except GEOSException:  # robustness failure on near-coincident edges: overlay on a grid
            inter = shapely.intersection(polys[a], polys[b], grid_size=tol)
        if inter.area > OVERLAP_RTOL * min(areas[a], areas[b]):
            parts = [g for g in getattr(inter, "geoms", [inter]) if g.area > 0]
            spot = (
                _fmt(shapely.get_coordinates(parts[0].representative_point())[0]) if parts else "?"
            )
            raise DomainError(
                f"{labels[b]} overlaps {labels[a]} near {spot} (common area {inter.area:.3g})"
            )


def _check_hole_in_shell(
    shell: int,
    h: int,
    rings: list[np.ndarray],
    ring_polys: np.ndarray,
    linear: np.ndarray,
    names: list[str],
) -> None:
    """Raise for a hole that is not inside its region's exterior (touching it at points is
    valid)."""
    inter = shapely.intersection(linear[shell], linear[h])
    if not inter.is_empty:
        where = _first_point(inter, rings[h][0])
        if shapely.covers(ring_polys[shell], ring_polys[h]):
            if shapely.get_dimensions(inter) == 0:
                return  # touching at points: valid
            raise DomainError(f"{names[h]} touches the exterior along a segment near {where}")
        if shapely.relate(ring_polys[shell], ring_polys[h])[0] == "2":
            raise DomainError(f"{names[h]} crosses the exterior near {where}")
        raise DomainError(f"{names[h]} lies outside the exterior, touching it near {where}")
    raise DomainError(f"{names[h]} lies outside the exterior near {_fmt(rings[h][0])}")


def _check_hole_pair(
    na: int,
    nb: int,
    rings: list[np.ndarray],
    ring_polys: np.ndarray,
    linear: np.ndarray,
    names: list[str],
) -> None:
    """Raise for two holes of one region whose interiors overlap or that touch along a
    segment (touching at points is valid)."""
    short_a, short_b = names[na].split(" of ")[0], names[nb].split(" of ")[0]
    inter = shapely.intersection(linear[na], linear[nb])
    if not inter.is_empty:
        where = _first_point(inter, rings[nb][0])
        if shapely.relate(ring_polys[na], ring_polys[nb])[0] != "F":
            raise DomainError(f"{names[nb]} overlaps {short_a} near {where}")
        if shapely.get_dimensions(inter) == 0:
            return  # touching at points: valid
        raise DomainError(f"{names[nb]} touches {short_a} along a segment near {where}")
    if shapely.contains(ring_polys[na], ring_polys[nb]):
        raise DomainError(f"{names[nb]} lies inside {short_a} near {_fmt(rings[nb][0])}")
    raise DomainError(f"{names[na]} lies inside {short_b} near {_fmt(rings[na][0])}")


def _check_self_touch(ring: np.ndarray, line: BaseGeometry, name: str) -> None:
    """Raise unless the ring only touches itself at vertices (visited twice, passes not
    crossing there) and crosses itself nowhere else."""
    check_touches([ring], [name])
    noded = shapely.get_coordinates(shapely.node(line))
    extra = ~np.isin(noded.view(np.complex128).ravel(),
                     np.ascontiguousarray(ring + 0.0).view(np.complex128).ravel())
    if extra.any():
        raise DomainError(f"{name} crosses itself near {_fmt(noded[int(np.argmax(extra))])}")
