"""Embedded constraints: points and polylines inside a region that the mesh must conform to.

A `Constraint` is a point (its ``xy`` one row) or a polyline (open: a crack, possibly with free
tips; closed: a material interface) lying in one region of a domain. The mesh conforms to it:
every vertex of a constraint is a mesh vertex and every segment is a chain of mesh edges.

Constraints come with the domain (GeoJSON Point / MultiPoint / LineString / MultiLineString
features, with an optional ``"region"`` property naming the region's index and a ``"name"``;
open lines of a DXF or SVG drawing) or through ``mesh(domain, size, embed=[...])``, whose
items are read by `parse`. How the mesher makes the mesh follow them is in
`quadfront._cuts` (curves: pieces of the region joined along the curves and along chords from
their free tips) and `quadfront._pinning` (points inside a region: the nearest mesh vertex moved
onto them and held). `edges` recovers a constraint's mesh edges from the geometry, and
`reasons` says why a mesh does not conform (used by `quadfront.validate.check`).
"""
from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from quadfront.errors import DomainError

__all__ = ["Constraint", "edges", "node_sets", "parse", "reasons", "resolve"]

ON_RTOL = 1e-6
"""A mesh vertex lies on a constraint segment within this times the segment's length (or the
coordinates' rounding, if larger)."""
_GEOJSON_KINDS = ("Point", "MultiPoint", "LineString", "MultiLineString")


@dataclass(frozen=True, eq=False)
class Constraint:
    """A point (``xy`` of shape (1, 2)) or a polyline (``xy`` (n, 2), n >= 2) to conform to.

    ``region`` is the index of the region it lies in (None: found by containment, a curve
    crossing from one region into another is embedded in both); ``closed`` polylines are
    stored open (first != last). ``name`` labels its node set (``NS_<NAME>`` in Abaqus files).
    """

    xy: np.ndarray
    name: str
    region: int | None = None
    closed: bool = False

    def __post_init__(self) -> None:
        xy = np.array(self.xy, dtype=np.float64, copy=True).reshape(-1, 2) + 0.0
        xy.setflags(write=False)
        object.__setattr__(self, "xy", xy)

    @property
    def kind(self) -> str:
        """"point" or "curve"."""
        return "point" if len(self.xy) == 1 else "curve"

    def segments(self) -> np.ndarray:
        """(k, 2, 2): the polyline's segments (a closed one's last joins back to its first)."""
        if self.kind == "point":
            return np.zeros((0, 2, 2))
        xy = np.vstack([self.xy, self.xy[:1]]) if self.closed else self.xy
        return np.stack([xy[:-1], xy[1:]], axis=1)

    def geometry(self) -> shapely.Geometry:
        if self.kind == "point":
            return shapely.points(self.xy[0])
        return shapely.linestrings(np.vstack([self.xy, self.xy[:1]]) if self.closed else self.xy)

    def to_geojson(self) -> dict:
        """A GeoJSON Point or LineString feature (a closed curve repeats its first point)."""
        xy = np.vstack([self.xy, self.xy[:1]]) if self.closed else self.xy
        geom = ({"type": "Point", "coordinates": xy[0].tolist()} if self.kind == "point"
                else {"type": "LineString", "coordinates": xy.tolist()})
        props: dict = {"name": self.name}
        if self.region is not None:
            props["region"] = self.region
        return {"type": "Feature", "properties": props, "geometry": geom}

    def moved(self, xy: np.ndarray) -> Constraint:
        """The same constraint with the coordinates ``xy`` (e.g. normalised)."""
        return Constraint(xy, self.name, self.region, self.closed)


# --------------------------------------------------------------------------- reading


def parse(items: Any, start: int = 0) -> list[Constraint]:
    """Constraints from ``items``: one or a list of `Constraint`, shapely Point / MultiPoint /
    LineString / LinearRing / MultiLineString, GeoJSON geometries or Features of those kinds
    (properties ``region``, ``name``), an (x, y) point or an (n, 2) polyline (closed when its
    first and last points are equal). ``start`` numbers the default names
    (``constraint_<i>``)."""
    if items is None:
        return []
    if _single(items):
        items = [items]
    out: list[Constraint] = []
    for k, item in enumerate(items):
        out += _one(item, f"embedded item {k}", start + len(out))
    return out


def _single(obj: Any) -> bool:
    if isinstance(obj, (Constraint, shapely.Geometry, dict)):
        return True
    try:
        arr = np.asarray(obj, dtype=np.float64)
    except (ValueError, TypeError):
        return False
    return arr.ndim in (1, 2) and arr.shape[-1] == 2 and arr.size > 0


def _one(item: Any, where: str, index: int) -> list[Constraint]:
    if isinstance(item, Constraint):
        return [item]
    if isinstance(item, shapely.Geometry):
        return from_shapely(item, where, index)
    if isinstance(item, dict):
        if item.get("type") == "Feature":
            return from_geojson(item.get("geometry"), item.get("properties") or {}, where, index)
        return from_geojson(item, {}, where, index)
    try:
        arr = np.asarray(item, dtype=np.float64)
    except (ValueError, TypeError):
        raise DomainError(f"{where} is not a point, a polyline or a geometry") from None
    if arr.ndim == 1 and arr.shape == (2,):
        return [make(arr[None], f"constraint_{index}", None, where)]
    if arr.ndim == 2 and arr.shape[1] == 2:
        return [make(arr, f"constraint_{index}", None, where)]
    raise DomainError(f"{where} is not an (x, y) point nor an (n, 2) polyline (shape "
                      f"{arr.shape})")


def from_geojson(geom: Any, props: dict, where: str, index: int) -> list[Constraint]:
    """The constraints of one GeoJSON Point / MultiPoint / LineString / MultiLineString."""
    if not isinstance(geom, dict) or geom.get("type") not in _GEOJSON_KINDS:
        kind = geom.get("type") if isinstance(geom, dict) else type(geom).__name__
        raise DomainError(f"{where} is a {kind}; an embedded constraint is a Point, MultiPoint,"
                          " LineString or MultiLineString")
    region = props.get("region")
    if region is not None and (isinstance(region, bool) or not isinstance(region, int)):
        raise DomainError(f"{where}: the region property must be a region index, got "
                          f"{region!r}")
    name = props.get("name")
    name = str(name) if name is not None else f"constraint_{index}"
    coords = geom.get("coordinates")
    if not isinstance(coords, (list, tuple)) or not coords:
        raise DomainError(f"{where}: the {geom['type']} has no coordinates")
    kind = geom["type"]
    if kind == "Point":
        parts = [[coords]]
    elif kind == "MultiPoint":
        parts = [[c] for c in coords]
    elif kind == "LineString":
        parts = [coords]
    else:
        parts = list(coords)
    return [make(_xy(p, where), name, region, where) for p in parts]


def from_shapely(geom: shapely.Geometry, where: str, index: int) -> list[Constraint]:
    """The constraints of a shapely point, line or collection of them."""
    name = f"constraint_{index}"
    if geom.is_empty:
        raise DomainError(f"{where} is empty")
    kind = geom.geom_type
    if kind in ("Point", "LineString", "LinearRing"):
        return [make(shapely.get_coordinates(geom), name, None, where)]
    if kind in ("MultiPoint", "MultiLineString", "GeometryCollection"):
        return [c for g in shapely.get_parts(geom) for c in from_shapely(g, where, index)]
    raise DomainError(f"{where} is a {kind}; an embedded constraint is a point or a line")


def _xy(coords: Any, where: str) -> np.ndarray:
    try:
        rows = [[float(c[0]), float(c[1])] for c in coords]
    except (TypeError, ValueError, IndexError):
        raise DomainError(f"{where} has a vertex that is not an (x, y) pair") from None
    return np.array(rows, dtype=np.float64).reshape(-1, 2)


def make(xy: np.ndarray, name: str, region: int | None, where: str) -> Constraint:
    """A checked `Constraint`: finite, consecutive duplicates dropped, closed when the last
    point repeats the first."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if not len(xy):
        raise DomainError(f"{where} has no points")
    if not np.isfinite(xy).all():
        raise DomainError(f"{where} has a non-finite coordinate")
    # duplicates: closer than DUPLICATE_RTOL of the curve's extent (or the rounding)
    tol = max(1e-12 * float(np.ptp(xy, axis=0).max()),
              4 * np.finfo(np.float64).eps * float(np.abs(xy).max()))
    keep = np.r_[True, np.hypot(*np.diff(xy, axis=0).T) > tol]
    xy = xy[keep]
    closed = len(xy) > 3 and float(np.hypot(*(xy[0] - xy[-1]))) <= tol
    if closed:
        xy = xy[:-1]
    if len(xy) == 2 and float(np.hypot(*(xy[0] - xy[1]))) <= tol:
        xy = xy[:1]
    if len(keep) > 1 and len(xy) == 1:
        raise DomainError(f"{where} is a line with fewer than two distinct points")
    return Constraint(xy, name, region, closed)


# --------------------------------------------------------------------------- checking


def resolve(constraints: Sequence[Constraint], regions: Sequence[Any]) -> tuple[Constraint, ...]:
    """Check every constraint lies in the region it names (or in the domain when it names
    none); DomainError naming the constraint and a point otherwise."""
    if not constraints:
        return ()
    polys = [shapely.Polygon(r.exterior, list(r.holes)) for r in regions]
    pts = np.concatenate([r.exterior for r in regions])
    span = float(np.ptp(pts, axis=0).max())
    tol = max(1e-9 * span, 64 * np.finfo(np.float64).eps * float(np.abs(pts).max()))
    everything = shapely.union_all(polys) if len(polys) > 1 else polys[0]
    for k, c in enumerate(constraints):
        label = f"embedded constraint {k} ({c.name})"
        if c.region is not None and not 0 <= c.region < len(regions):
            raise DomainError(f"{label} names region {c.region}, but the domain has "
                              f"{len(regions)} region(s)")
        target = polys[c.region] if c.region is not None else everything
        geom = c.geometry()
        if shapely.covers(target, geom):
            continue
        outside = shapely.difference(geom, shapely.buffer(target, tol))
        if shapely.is_empty(outside):
            continue
        where = _fmt(shapely.get_coordinates(shapely.difference(geom, target))[0])
        what = f"region {c.region}" if c.region is not None else "the domain"
        raise DomainError(f"{label} leaves {what} near {where}")
    return tuple(constraints)


def _fmt(p: np.ndarray) -> str:
    return f"({float(p[0]):.10g}, {float(p[1]):.10g})"


def _on_tolerance(points: np.ndarray, length: np.ndarray) -> np.ndarray:
    rounding = 16 * np.finfo(np.float64).eps * float(np.abs(points).max(initial=1.0))
    return np.maximum(ON_RTOL * length, rounding)


def edges(points: np.ndarray, quads: np.ndarray, constraints: Sequence[Constraint]
          ) -> tuple[np.ndarray, np.ndarray]:
    """``(edges (k, 2), tag (k,))``: the mesh edges lying along the constraints' segments, each
    with the index of its constraint (a point constraint has none)."""
    from quadfront.topology import unique_edges

    out_e, out_t = [np.zeros((0, 2), np.int64)], [np.zeros(0, np.int64)]
    if not len(quads) or not constraints:
        return out_e[0], out_t[0]
    mesh_edges, _ = unique_edges(np.asarray(quads, np.int64), len(points))
    lines = shapely.linestrings(points[mesh_edges])
    tree = shapely.STRtree(lines)
    for k, c in enumerate(constraints):
        for a, b in c.segments():
            tol = float(_on_tolerance(points, np.array([np.hypot(*(b - a))]))[0])
            near = tree.query(shapely.linestrings([a, b]), predicate="dwithin", distance=tol)
            if not len(near):
                continue
            e = mesh_edges[near]
            on = _on_segment(points[e[:, 0]], a, b, tol) & _on_segment(points[e[:, 1]], a, b, tol)
            out_e.append(e[on])
            out_t.append(np.full(int(on.sum()), k, np.int64))
    e, t = np.vstack(out_e), np.concatenate(out_t)
    _, first = np.unique(np.column_stack([e, t]), axis=0, return_index=True)
    first.sort()
    return e[first], t[first]


def onto_segments(points: np.ndarray, quads: np.ndarray, constraints: Sequence[Constraint],
                  first: int, lean: float = 0.25) -> np.ndarray:
    """``points`` with the vertices from ``first`` on that lie close to a constraint segment
    (off it by at most ``lean`` times their distance from its nearer end: within 14 degrees)
    moved onto it, where every quad around stays strictly convex: the stack of boundary layers
    at a vertex where a curve leaves the layered boundary follows the boundary's normal, not
    the curve."""
    from quadfront.smoothing import scaled_jacobian_min

    points = points.copy()
    new = np.arange(first, len(points))
    if not len(new):
        return points
    tree = shapely.STRtree(shapely.points(points[new]))
    for c in constraints:
        for a, b in c.segments():
            ab = b - a
            length = float(np.hypot(*ab))
            near = new[tree.query(shapely.linestrings([a, b]), predicate="dwithin",
                                  distance=0.5 * lean * length)]
            for v in near.tolist():
                t = float((points[v] - a) @ ab) / length ** 2
                off = abs(float(_cross2(points[v] - a, ab))) / length
                if not 0.0 < t < 1.0 or off > lean * min(t, 1.0 - t) * length:
                    continue
                star = quads[(quads == v).any(axis=1)]
                old = points[v].copy()
                points[v] = a + t * ab
                if len(star) and scaled_jacobian_min(points, star).min() <= 0:
                    points[v] = old
    return points


def _cross2(u: np.ndarray, v: np.ndarray) -> float:
    return u[0] * v[1] - u[1] * v[0]


def _on_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray, tol: float) -> np.ndarray:
    ab = b - a
    ll = float(ab @ ab)
    t = ((p - a) @ ab) / ll
    foot = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    return np.hypot(*(p - foot).T) <= tol


def reasons(points: np.ndarray, quads: np.ndarray, constraints: Sequence[Constraint],
            limit: int = 5) -> list[str]:
    """Why the mesh does not conform to the constraints (empty when it does): a point that is
    no mesh vertex, a segment that is not a chain of mesh edges from one end to the other."""
    points = np.asarray(points, np.float64)
    used = np.unique(np.asarray(quads, np.int64))
    out: list[str] = []
    if not len(used):
        return ["the mesh has no quads to conform to the embedded constraints"]
    tree = shapely.STRtree(shapely.points(points[used]))
    found_e, found_t = edges(points, quads, constraints)
    for k, c in enumerate(constraints):
        label = f"embedded constraint {k} ({c.name})"
        if c.kind == "point":
            tol = float(_on_tolerance(points, np.array([0.0]))[0])
            i, d = tree.query_nearest(shapely.points(c.xy[0]), return_distance=True)
            scale = _local_scale(points, quads, used[int(np.ravel(i)[-1])])
            if d[0] > max(tol, ON_RTOL * scale):
                out.append(f"{label}: the point {_fmt(c.xy[0])} is not a mesh vertex")
            continue
        mine = found_e[found_t == k]
        for a, b in c.segments():
            gap = _chain_gap(points, mine, a, b)
            if gap is not None:
                out.append(f"{label}: the segment {_fmt(a)}-{_fmt(b)} is not a chain of mesh "
                           f"edges near {_fmt(gap)}")
                break
        if len(out) >= limit:
            break
    return out[:limit]


def _local_scale(points: np.ndarray, quads: np.ndarray, v: int) -> float:
    q = np.asarray(quads)[(np.asarray(quads) == v).any(axis=1)]
    return float(np.ptp(points[q.ravel()], axis=0).max()) if len(q) else 0.0


def _chain_gap(points: np.ndarray, mine: np.ndarray, a: np.ndarray, b: np.ndarray):
    """None when the edges ``mine`` on segment a-b chain from a to b; else a point where not."""
    ab = b - a
    length = float(np.hypot(*ab))
    tol = float(_on_tolerance(points, np.array([length]))[0])
    if not len(mine):
        return 0.5 * (a + b)
    pa, pb = points[mine[:, 0]], points[mine[:, 1]]
    ta = ((pa - a) @ ab) / length ** 2
    tb = ((pb - a) @ ab) / length ** 2
    lo, hi = np.minimum(ta, tb), np.maximum(ta, tb)
    keep = (hi > tol / length) & (lo < 1 - tol / length)
    lo, hi = lo[keep], hi[keep]
    order = np.argsort(lo)
    reach = 0.0
    for s, e in zip(lo[order].tolist(), hi[order].tolist()):
        if s > reach + tol / length:
            return a + reach * ab
        reach = max(reach, e)
    if reach < 1 - tol / length:
        return a + reach * ab
    return None


# --------------------------------------------------------------------------- node sets


def node_sets(constraints: Sequence[Constraint], edge_list: np.ndarray, tag: np.ndarray,
              points: np.ndarray, reserved: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """Per constraint name (upper case, Abaqus-safe, made unique against ``reserved``): the
    sorted mesh vertex ids on it (a point constraint: its vertex)."""
    taken = {r.upper() for r in reserved}
    by_name: dict[str, list[np.ndarray]] = {}
    label: dict[str, str] = {}
    for k, c in enumerate(constraints):
        if c.name not in label:
            base = re.sub(r"[^A-Za-z0-9_]", "_", c.name).upper() or "CONSTRAINT"
            name, n = base, 1
            while name in taken:
                name, n = f"{base}_{n}", n + 1
            taken.add(name)
            label[c.name] = name
        ids = by_name.setdefault(label[c.name], [])
        if c.kind == "point":
            d = np.hypot(*(points - c.xy[0]).T)
            ids.append(np.array([int(np.argmin(d))]))
        else:
            ids.append(np.unique(edge_list[tag == k]))
    return {name: np.unique(np.concatenate(parts)).astype(np.int64)
            for name, parts in by_name.items()}


def quality_near(points: np.ndarray, quads: np.ndarray, edge_list: np.ndarray,
                 constraints: Sequence[Constraint]) -> dict:
    """Worst and mean scaled Jacobian of the quads with a vertex on a constraint."""
    from quadfront.quality import per_quad_scaled_jacobian

    on = np.zeros(len(points), bool)
    on[edge_list.ravel()] = True
    for c in constraints:
        if c.kind == "point":
            on[int(np.argmin(np.hypot(*(points - c.xy[0]).T)))] = True
    near = on[quads].any(axis=1)
    if not near.any():
        return {"constraint_sj_worst": None, "constraint_sj_mean": None}
    sj = per_quad_scaled_jacobian(points, quads[near])
    return {"constraint_sj_worst": float(sj.min()), "constraint_sj_mean": float(sj.mean())}
