"""DXF drawings (through ezdxf) read into conformal regions.

Read from the model space (block references exploded): LINE, ARC, CIRCLE, ELLIPSE, SPLINE,
LWPOLYLINE and POLYLINE (2D with bulges = arcs, or 3D), flat in the XY plane. Curve ends
closer than the join tolerance (`quadfront.drawings.JOIN_RTOL` times the drawing's diagonal)
become one vertex, so chains of curves close into loops whatever their order or direction.

On each layer the curves cut the plane into faces; a face is filled when an even number of
the other faces' outlines enclose it (nesting by containment: an outer loop is a region, the
loops inside it its holes, an island inside a hole a new region). Layers nest the same way:
where filled faces of two layers overlap, the common area is a hole (so holes may be drawn
on a layer of their own; a face drawn again on another layer counts once). Faces of different layers that meet along a curve, or one of which
fills a hole of the other, are conformal regions: a curve drawn on two layers is flattened
once, so both sides carry the same vertices. ``$INSUNITS`` is reported as the drawing's units.
Open curves (chains with a free end, or joining two loops without closing a face) lying in
a region are embedded constraints (``quadfront.embed``: a crack, a line of nodes), named by
their layer. Entities not read (TEXT, HATCH, DIMENSION, POINT, tilted arcs, open curves
outside every region, ...) are named in one `quadfront.drawings.DrawingWarning`.
"""
from __future__ import annotations

import math
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any, Callable

import numpy as np
import shapely

from quadfront import drawings_common as dr
from quadfront.errors import DomainError

__all__ = ["read_dxf"]

_TWO_PI = 2.0 * math.pi


class _Piece:
    """One curve between two ends: a line, a circular arc or another curve (`flat(tol)`)."""

    __slots__ = ("layer", "kind", "p0", "p1", "arc", "flat", "n0", "n1", "points")

    def __init__(self, layer: str, kind: str, p0: Any, p1: Any, arc: tuple | None = None,
                 flat: Callable[[float], np.ndarray] | None = None) -> None:
        self.layer, self.kind = layer, kind
        self.p0 = np.array((p0[0], p0[1]), dtype=np.float64)
        self.p1 = np.array((p1[0], p1[1]), dtype=np.float64)
        self.arc = arc        # (cx, cy, r, sweep) of an arc, sweep signed (radians)
        self.flat = flat      # tol -> (n, 2) points of another curve, from p0 to p1
        self.n0 = self.n1 = -1
        self.points: np.ndarray | None = None


def read_dxf(path: Path, tolerance: float | None = None) -> dr.Drawing:
    ezdxf = dr.require("ezdxf", ".dxf")
    try:
        doc = ezdxf.readfile(str(path))
    except ezdxf.DXFError as exc:
        raise DomainError(f"malformed DXF in {path}: {str(exc).strip() or type(exc).__name__}"
                          ) from None
    except UnicodeDecodeError:
        raise DomainError(f"cannot read {path}: not a DXF file (undecodable text)") from None
    except OSError as exc:
        raise DomainError(f"cannot read {path}: {exc.strerror or exc}") from None
    skipped: Counter = Counter()
    pieces: list[_Piece] = []
    for entity, layer in _entities(doc.modelspace(), None, skipped):
        try:
            _read_entity(entity, layer, pieces, skipped)
        except Exception:  # noqa: BLE001 (a broken entity is skipped and named, not fatal)
            skipped[f"unreadable {entity.dxftype()}"] += 1
    units = _units(doc)
    if not pieces:
        dr.warn_skipped(str(path), skipped)
        raise DomainError(f"{path} holds no curve to mesh (LINE, ARC, CIRCLE, ELLIPSE, SPLINE, "
                          "LWPOLYLINE or POLYLINE in the model space)")
    try:
        regions, open_ends, n_short, embedded = _regions(pieces, tolerance, str(path))
    except shapely.errors.GEOSException as exc:
        raise DomainError(f"cannot make regions of the curves in {path}: {exc}") from None
    if n_short:
        skipped["curves shorter than the join tolerance"] += n_short
    extra = []
    if open_ends:
        where = dr.fmt(open_ends[0][1])
        extra.append(f"{len(open_ends)} open curve ends that close no loop (first near {where}"
                     f" on layer {open_ends[0][0]!r})")
    dr.warn_skipped(str(path), skipped, extra)
    return dr.to_drawing(regions, units, str(path), embedded)


def _units(doc: Any) -> str:
    from ezdxf import units

    code = doc.header.get("$INSUNITS", 0)
    try:
        name = units.unit_name(int(code))
    except (ValueError, TypeError, KeyError):
        name = None
    return str(name or f"unknown ($INSUNITS {code})").lower()


def _entities(space: Any, parent_layer: str | None, skipped: Counter, depth: int = 0):
    """(entity, layer) of a layout, block references exploded (layer 0 takes the insert's)."""
    for e in space:
        layer = e.dxf.get("layer", "0")
        if layer == "0" and parent_layer is not None:
            layer = parent_layer
        if e.dxftype() == "INSERT":
            if depth > 16:
                skipped["INSERT nested too deeply"] += 1
                continue
            try:
                virtual = list(e.virtual_entities())
            except Exception:  # noqa: BLE001 (a broken block is skipped and named, not fatal)
                skipped["unreadable INSERT"] += 1
                continue
            yield from _entities(virtual, layer, skipped, depth + 1)
        else:
            yield e, layer


def _flat_sign(e: Any) -> int | None:
    """+1 / -1 when the entity's extrusion is +z / -z (OCS x mirrored), None if tilted."""
    z = e.dxf.get("extrusion", (0.0, 0.0, 1.0))
    if abs(z[0]) > 1e-9 or abs(z[1]) > 1e-9 or abs(abs(z[2]) - 1.0) > 1e-9:
        return None
    return 1 if z[2] > 0 else -1


def _read_entity(e: Any, layer: str, pieces: list[_Piece], skipped: Counter) -> None:
    kind = e.dxftype()
    if kind == "LINE":
        pieces.append(_Piece(layer, "line", e.dxf.start, e.dxf.end))
    elif kind in ("ARC", "CIRCLE"):
        sign = _flat_sign(e)
        if sign is None:
            skipped[f"tilted {kind}"] += 1
            return
        c, r = e.dxf.center, float(e.dxf.radius)
        if kind == "CIRCLE":
            a0, sweep = 0.0, _TWO_PI
        else:
            a0 = math.radians(e.dxf.start_angle)
            sweep = (math.radians(e.dxf.end_angle) - a0) % _TWO_PI or _TWO_PI
        _add_arc(pieces, layer, (sign * c[0], c[1]), r, sign, a0, sweep)
    elif kind == "ELLIPSE":
        _add_ellipse(e, layer, pieces)
    elif kind == "SPLINE":
        _add_spline(e, layer, pieces)
    elif kind == "LWPOLYLINE":
        sign = _flat_sign(e)
        if sign is None:
            skipped["tilted LWPOLYLINE"] += 1
            return
        pts = [(x, y, b) for x, y, b in e.get_points("xyb")]
        _add_polyline(pieces, layer, pts, bool(e.closed), sign)
    elif kind == "POLYLINE" and (e.is_2d_polyline or e.is_3d_polyline):
        sign = 1 if e.is_3d_polyline else _flat_sign(e)
        if sign is None:
            skipped["tilted POLYLINE"] += 1
            return
        pts = [(v.dxf.location[0], v.dxf.location[1],
                0.0 if e.is_3d_polyline else v.dxf.get("bulge", 0.0)) for v in e.vertices]
        _add_polyline(pieces, layer, pts, bool(e.is_closed), sign)
    else:
        skipped[kind] += 1


def _add_arc(pieces: list[_Piece], layer: str, c: Any, r: float, sign: int, a0: float,
             sweep: float) -> None:
    """The arc of centre ``c`` (WCS) from OCS angle ``a0`` turning by ``sweep`` (OCS, > 0)."""
    if sign < 0:  # mirrored OCS: angle a becomes pi - a and the arc turns clockwise
        a0, sweep = math.pi - a0, -sweep
    p0 = (c[0] + r * math.cos(a0), c[1] + r * math.sin(a0))
    p1 = (c[0] + r * math.cos(a0 + sweep), c[1] + r * math.sin(a0 + sweep))
    pieces.append(_Piece(layer, "arc", p0, p1, arc=(float(c[0]), float(c[1]), r, sweep)))


def _add_polyline(pieces: list[_Piece], layer: str, pts: list[tuple], closed: bool,
                  sign: int) -> None:
    n = len(pts)
    for i in range(n if closed else n - 1):
        (x0, y0, b), (x1, y1, _) = pts[i], pts[(i + 1) % n]
        p0, p1 = np.array([sign * x0, y0]), np.array([sign * x1, y1])
        b = sign * float(b or 0.0)
        chord = float(np.hypot(*(p1 - p0)))
        if abs(b) < 1e-12 or chord == 0.0:
            pieces.append(_Piece(layer, "line", p0, p1))
            continue
        theta = 4.0 * math.atan(b)                     # the included angle, CCW when > 0
        r = chord / (2.0 * abs(math.sin(theta / 2.0)))
        mid, d = 0.5 * (p0 + p1), (p1 - p0) / chord
        normal = np.array([-d[1], d[0]])
        h = r * math.cos(theta / 2.0) * (1.0 if b > 0 else -1.0)   # signed centre offset
        c = mid + normal * h
        pieces.append(_Piece(layer, "arc", p0, p1, arc=(float(c[0]), float(c[1]), r, theta)))


def _add_ellipse(e: Any, layer: str, pieces: list[_Piece]) -> None:
    ct = e.construction_tool()
    t0 = float(ct.start_param)
    sweep = (float(ct.end_param) - t0) % _TWO_PI or _TWO_PI
    major = float(ct.major_axis.magnitude)

    def flat(tol: float) -> np.ndarray:
        ts = dr.grid_angles(t0, sweep, dr.circle_divisions(major, tol))
        inner = [(v[0], v[1]) for v in ct.vertices(ts.tolist())] if len(ts) else []
        return np.array([p0, *inner, p1], dtype=np.float64)

    p0, p1 = ((v[0], v[1]) for v in ct.vertices([t0, t0 + sweep]))
    pieces.append(_Piece(layer, "curve", p0, p1, flat=flat))


def _add_spline(e: Any, layer: str, pieces: list[_Piece]) -> None:
    bs = e.construction_tool()
    knots = list(bs.knots())
    # the curve is defined between knots[degree] and knots[-degree - 1] (an unclamped, e.g.
    # closed, spline's knot vector reaches beyond the curve)
    t0, t1 = float(knots[bs.degree]), float(knots[len(knots) - bs.degree - 1])
    spans = sorted({float(k) for k in knots if t0 <= k <= t1})
    p0, p1 = bs.point(t0), bs.point(t1)

    def flat(tol: float) -> np.ndarray:
        return _spline_points(bs, spans, tol)

    pieces.append(_Piece(layer, "curve", p0, p1, flat=flat))


def _spline_points(bs: Any, spans: list[float], tol: float) -> np.ndarray:
    """Points of the B-spline ``bs`` over its knot ``spans``: each span in 8 steps, each step
    halved until the curve's midpoint and quarter points lie within ``tol`` of the chord."""
    ts = np.concatenate([np.linspace(a, b, 9)[:-1] for a, b in zip(spans[:-1], spans[1:])]
                        + [[spans[-1]]])

    def at(t: np.ndarray) -> np.ndarray:
        return np.array([(v[0], v[1]) for v in bs.points(t.tolist())], dtype=np.float64)

    pts = at(ts)
    for _ in range(20):
        a, b = pts[:-1], pts[1:]
        probes = [at(ts[:-1] + f * np.diff(ts)) for f in (0.25, 0.5, 0.75)]
        chord = b - a
        length = np.maximum(np.hypot(*chord.T), np.finfo(np.float64).tiny)
        dev = np.max([np.abs(chord[:, 0] * (q[:, 1] - a[:, 1]) - chord[:, 1] * (q[:, 0] - a[:, 0]))
                      / length for q in probes], axis=0)
        split = dev > tol
        if not split.any():
            break
        mids = ts[:-1][split] + 0.5 * np.diff(ts)[split]
        ts = np.sort(np.concatenate([ts, mids]))
        pts = at(ts)
    return pts


# --- from pieces to regions -------------------------------------------------------------------


def _bounds(pieces: list[_Piece]) -> tuple[np.ndarray, np.ndarray]:
    pts = [p.p0 for p in pieces] + [p.p1 for p in pieces]
    for p in pieces:
        if p.arc is not None:
            cx, cy, r, _ = p.arc
            pts += [np.array([cx - r, cy - r]), np.array([cx + r, cy + r])]
    arr = np.array(pts)
    if not np.isfinite(arr).all():
        raise DomainError("the drawing has a non-finite coordinate")
    return arr.min(axis=0), arr.max(axis=0)


def _clusters(points: np.ndarray, tol: float, also: np.ndarray | None = None) -> np.ndarray:
    """Cluster id (the index of its first member) of each point; ``also`` values must agree."""
    parent = np.arange(len(points))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    geoms = shapely.points(points)
    ii, jj = shapely.STRtree(geoms).query(geoms, predicate="dwithin", distance=tol)
    sel = ii < jj
    if also is not None:
        sel &= np.abs(also[ii] - also[jj]) <= tol
    for a, b in zip(ii[sel].tolist(), jj[sel].tolist()):
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    return np.array([find(i) for i in range(len(points))])


def _flatten(pieces: list[_Piece], nodes: np.ndarray, flat_tol: float, join_tol: float
             ) -> None:
    arcs = [p for p in pieces if p.kind == "arc"]
    if arcs:  # one centre and radius per drawn circle, so its arcs share the angle grid
        data = np.array([p.arc for p in arcs])
        ids = _clusters(data[:, :2], join_tol, data[:, 2])
        for p, k in zip(arcs, ids.tolist()):
            cx, cy, r, sweep = data[k][0], data[k][1], data[k][2], p.arc[3]
            p.arc = (float(cx), float(cy), float(r), sweep)
    ends = sorted({p.n0 for p in pieces} | {p.n1 for p in pieces})
    end_pts = nodes[ends]
    tree = shapely.STRtree(shapely.points(end_pts))
    for p in pieces:
        a, b = nodes[p.n0], nodes[p.n1]
        if p.kind == "line":
            p.points = _split_line(a, b, (p.n0, p.n1), ends, end_pts, tree, join_tol)
        elif p.kind == "arc":
            p.points = _arc_points(p, a, b, ends, end_pts, tree, flat_tol, join_tol)
        else:
            pts = p.flat(flat_tol)
            pts[0], pts[-1] = a, b
            p.points = pts


def _split_line(a: np.ndarray, b: np.ndarray, own: tuple[int, int], ends: list[int],
                end_pts: np.ndarray, tree: Any, join_tol: float) -> np.ndarray:
    """The line from ``a`` to ``b`` through the curve ends lying on it (T-junctions)."""
    near = tree.query(shapely.linestrings([a, b]), predicate="dwithin", distance=join_tol)
    ab = b - a
    length2 = float(ab @ ab)
    inner = []
    for k in near.tolist():
        if ends[k] in own:
            continue
        t = float((end_pts[k] - a) @ ab) / length2
        q = end_pts[k]
        if 0.0 < t < 1.0 and min(np.hypot(*(q - a)), np.hypot(*(q - b))) > join_tol:
            inner.append((t, k))
    if not inner:
        return np.array([a, b])
    return np.array([a, *(end_pts[k] for _, k in sorted(inner)), b])


def _arc_points(p: _Piece, a: np.ndarray, b: np.ndarray, ends: list[int], end_pts: np.ndarray,
                tree: Any, flat_tol: float, join_tol: float) -> np.ndarray:
    """The arc from ``a`` to ``b``: its circle's grid angles and the curve ends lying on it
    (where the same circle is split on another layer), with no grid angle within a quarter
    step of an end, as on the split side."""
    cx, cy, r, sweep = p.arc
    a0 = math.atan2(a[1] - cy, a[0] - cx)
    a1 = math.atan2(b[1] - cy, b[0] - cx)
    if p.n0 == p.n1 and abs(sweep) > math.pi:
        s = math.copysign(_TWO_PI, sweep)
    else:
        d = a1 - a0
        s = min((d + k * _TWO_PI for k in (-2, -1, 0, 1, 2)), key=lambda v: abs(v - sweep))
    n = dr.circle_divisions(r, flat_tol)
    step = _TWO_PI / n
    ang = dr.grid_angles(a0, s, n)
    sign = 1.0 if s > 0 else -1.0
    u_grid = (ang - a0) * sign
    pad = r + 2 * join_tol
    extra = []
    for k in tree.query(shapely.box(cx - pad, cy - pad, cx + pad, cy + pad)).tolist():
        if ends[k] in (p.n0, p.n1):
            continue
        q = end_pts[k]
        if abs(math.hypot(q[0] - cx, q[1] - cy) - r) > join_tol:
            continue
        u = ((math.atan2(q[1] - cy, q[0] - cx) - a0) * sign) % _TWO_PI
        if join_tol / r < u < abs(s) - join_tol / r:
            extra.append((u, q))
    pts = np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)])
    if extra:
        u_extra = np.array([u for u, _ in extra])
        keep = (np.abs(u_grid[:, None] - u_extra[None, :]) > 0.25 * step).all(axis=1)
        order = np.argsort(np.concatenate([u_grid[keep], u_extra]), kind="stable")
        pts = np.vstack([pts[keep], [q for _, q in extra]])[order]
    return np.vstack([a, pts, b])


def _dedupe(pieces: list[_Piece], flat_tol: float) -> None:
    """A curve drawn twice (on two layers, in either direction) gets one set of vertices."""
    groups: dict[tuple[int, int], list[_Piece]] = defaultdict(list)
    for p in pieces:
        if p.kind != "line":
            groups[(min(p.n0, p.n1), max(p.n0, p.n1))].append(p)
    for group in groups.values():
        firsts: list[tuple[_Piece, np.ndarray]] = []
        for p in group:
            mid = _midpoint(p.points)
            for q, qmid in firsts:
                if np.hypot(*(mid - qmid)) <= flat_tol:
                    same = p.n0 == q.n0 and (p.n0 != p.n1 or _same_turn(p.points, q.points))
                    p.points = q.points if same else q.points[::-1].copy()
                    break
            else:
                firsts.append((p, mid))


def _midpoint(pts: np.ndarray) -> np.ndarray:
    """The point half way along the polyline."""
    seg = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    half = 0.5 * cum[-1]
    i = min(int(np.searchsorted(cum, half, side="right")) - 1, len(seg) - 1)
    t = (half - cum[i]) / seg[i] if seg[i] > 0 else 0.0
    return pts[i] + t * (pts[i + 1] - pts[i])


def _same_turn(a: np.ndarray, b: np.ndarray) -> bool:
    def signed(p: np.ndarray) -> float:
        return float(np.sum(p[:-1, 0] * p[1:, 1] - p[1:, 0] * p[:-1, 1]))

    return (signed(a) > 0) == (signed(b) > 0)


def _regions(pieces: list[_Piece], tolerance: float | None, where: str
             ) -> tuple[list[tuple[str, Any]], list[tuple[str, np.ndarray]], int, list]:
    lo, hi = _bounds(pieces)
    flat_tol, join_tol = dr.tolerances(lo, hi, tolerance, where)
    ends = np.array([p.p0 for p in pieces] + [p.p1 for p in pieces])
    ids = _clusters(ends, join_tol)
    nodes = ends  # a cluster's vertex is its first member's coordinate
    n = len(pieces)
    for k, p in enumerate(pieces):
        p.n0, p.n1 = int(ids[k]), int(ids[n + k])
    kept = [p for p in pieces if not (p.n0 == p.n1 and (p.kind == "line" or p.kind == "arc"
                                                        and abs(p.arc[3]) < math.pi))]
    n_short = len(pieces) - len(kept)
    pieces = kept
    _flatten(pieces, nodes, flat_tol, join_tol)
    _dedupe(pieces, flat_tol)

    by_layer: dict[str, list[_Piece]] = defaultdict(list)
    for p in pieces:
        by_layer[p.layer].append(p)
    open_ends: list[tuple[str, np.ndarray]] = []
    items = []
    area_tol = dr.SLIVER_RTOL * float(np.prod(hi - lo) or np.hypot(*(hi - lo)) ** 2)
    lines = []
    for layer, group in by_layer.items():
        degree = Counter([p.n0 for p in group] + [p.n1 for p in group])
        ends = [(layer, nodes[v]) for v, d in degree.items() if d == 1]
        polys = dr.faces([p.points for p in group])
        depth = dr.nesting_depth(polys)
        items += [(f"layer {layer}", f, layer) for f, d in zip(polys, depth.tolist())
                  if d % 2 == 0 and f.area > area_tol]
        chains = _open_chains([p.points for p in group])
        lines += [(layer, xy) for xy in chains]
        open_ends += [(layer, xy, chains) for layer, xy in ends]
    regions = dr.even_odd_layers(items, area_tol)
    embedded, _ = dr.embedded(lines, regions, join_tol)
    # an open end that is the end of an embedded curve is read
    read = {tuple(c.xy[k]) for c in embedded for k in (0, -1)}
    open_ends = [(layer, xy) for layer, xy, _ in open_ends if tuple(xy) not in read]
    return regions, open_ends, n_short, embedded


def _open_chains(lines: list[np.ndarray]) -> list[np.ndarray]:
    """The noded linework of ``lines`` that bounds no face (dangling chains, and cuts between
    loops), merged into polylines."""
    geoms = [shapely.linestrings(a) for a in lines if len(a) >= 2]
    if not geoms:
        return []
    noded = shapely.get_parts(shapely.unary_union(geoms))
    _, cuts, dangles, _ = shapely.polygonize_full(noded)
    loose = shapely.union_all([cuts, dangles])
    if shapely.is_empty(loose):
        return []
    merged = shapely.line_merge(loose)
    return [shapely.get_coordinates(g) for g in shapely.get_parts(merged)
            if shapely.get_num_coordinates(g) >= 2]
