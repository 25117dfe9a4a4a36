"""Domain sources read into labelled raw rings, for `quadfront.domain.load` to clean and check.

A source is a path (GeoJSON or WKT, other extensions sniffed; DXF and SVG drawings by
extension, read by `quadfront.drawings`), a GeoJSON dict or string, WKT text, a shapely
geometry, or coordinate lists. Every polygon becomes one region, named
"region i" (with the feature it came from when the numbering differs); its rings are not
checked here. Point and line features (and members of a collection) are embedded constraints
(`quadfront.embed`), carried as the ``constraints`` of the returned list.
"""
from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.errors import GEOSException
from shapely.geometry import GeometryCollection, MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from quadfront.drawings_common import Drawing
from quadfront.errors import DomainError

_WKT_RE = re.compile(
    r"^\s*(SRID=\d+;\s*)?(MULTI)?(POINT|LINESTRING|POLYGON|CURVEPOLYGON|GEOMETRYCOLLECTION"
    r"|LINEARRING|TRIANGLE|TIN|POLYHEDRALSURFACE)\b",
    re.IGNORECASE,
)

Raw = list[tuple]  # (label, [exterior, hole, ...][, size]) per region; rings unchecked


class _WithConstraints(list):
    """Raw regions plus the embedded constraints found beside them (``quadfront.embed``)."""

    constraints: tuple = ()


def _carry(raw: list, found: list) -> list:
    if not found:
        return raw
    out = _WithConstraints(raw)
    out.constraints = tuple(found)
    return out


def parse(src: Any) -> Raw:
    if isinstance(src, Drawing):  # read already, e.g. by quadfront.drawings.read(path, tolerance)
        return src
    if isinstance(src, BaseGeometry):
        found: list = []
        return _carry(_label(_polygons_from_shapely(src, found)), found)
    if isinstance(src, dict):
        found = []
        return _carry(_label(_polygons_from_geojson(src, found)), found)
    if isinstance(src, bytes):
        raise DomainError("cannot read a domain from bytes; pass a path, a str or a GeoJSON dict")
    if isinstance(src, str):
        return _parse_string(src)
    if isinstance(src, os.PathLike):
        return _parse_file(Path(src))
    if isinstance(src, (list, tuple, np.ndarray)):
        return _label(_polygons_from_lists(src))
    raise DomainError(f"cannot read a domain from a {type(src).__name__}")


def _label(polys: list[tuple]) -> Raw:
    """Name regions 'region i', adding the feature they came from when numbering differs (a
    third entry, a feature's ``size`` property, is passed on)."""
    out = []
    for i, (origin, rings, *size) in enumerate(polys):
        name = f"region {i}"
        if origin is not None and origin != f"feature {i}":
            name += f" ({origin})"
        out.append((name, rings, *size))
    if not out:
        raise DomainError("the domain is empty: no polygons")
    return out


def _parse_string(s: str) -> Raw:
    text = s.strip()
    if not text:
        raise DomainError("the domain string is empty")
    if text[0] in "{[":
        return _from_json_text(text, "the GeoJSON string")
    if _WKT_RE.match(text):
        return _read_wkt(text, "the WKT string")
    if "\n" in text or "(" in text:
        raise DomainError(
            f"cannot read the domain string: neither GeoJSON, WKT nor a path: {text[:40]!r}"
        )
    return _parse_file(Path(s))


def _parse_file(path: Path) -> Raw:
    try:
        if not path.exists():
            raise DomainError(f"file not found: {path}")
        if path.is_dir():
            raise DomainError(f"is a directory, not a domain file: {path}")
        if path.suffix.lower() in (".dxf", ".svg"):  # drawings: their own parsers read the bytes
            from quadfront import drawings

            return drawings.read(path)
        data = path.read_bytes()
    except OSError as exc:
        raise DomainError(f"cannot read {path}: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise DomainError(f"cannot read {path}: not a text file (invalid UTF-8)") from None
    if not text.strip():
        raise DomainError(f"file is empty: {path}")
    ext = path.suffix.lower()
    where = str(path)
    if ext in (".geojson", ".json"):
        return _from_json_text(text, where)
    if ext == ".wkt":
        return _read_wkt(text, where)
    stripped = text.lstrip()
    if stripped[0] in "{[":
        return _from_json_text(text, where)
    if _WKT_RE.match(stripped):
        return _read_wkt(text, where)
    kind = "no extension" if not ext else f"unknown extension {ext!r}"
    raise DomainError(f"cannot read {path}: {kind} and the content is neither GeoJSON nor WKT")


def _from_json_text(text: str, where: str) -> Raw:
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DomainError(
            f"malformed JSON in {where}: {exc.msg} at line {exc.lineno} column {exc.colno}"
        ) from None
    except RecursionError:
        raise DomainError(f"malformed JSON in {where}: nested too deeply") from None
    if isinstance(obj, dict):
        found: list = []
        return _carry(_label(_polygons_from_geojson(obj, found)), found)
    if isinstance(obj, list):
        return _label(_polygons_from_lists(obj))
    raise DomainError(f"{where} holds a JSON {type(obj).__name__}, not a GeoJSON object")


def _read_wkt(text: str, where: str) -> Raw:
    try:
        found: list = []
        return _carry(_label(_polygons_from_shapely(shapely.from_wkt(text.strip()), found)),
                      found)
    except (GEOSException, ValueError, TypeError) as exc:
        # GEOS refuses unclosed and too short rings: read them ourselves for clearer messages
        if "closed linestring" in str(exc) or "number of points" in str(exc):
            polys = _unclosed_wkt_polygons(text)
            if polys is not None:
                return _label([(None, rings) for rings in polys])
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DomainError(f"malformed WKT in {where}: {first}") from None


_WKT_TOKEN_RE = re.compile(r"\s*(\(|\)|,|[^\s(),]+)")


def _unclosed_wkt_polygons(text: str) -> list[list[Any]] | None:
    """Polygons of a POLYGON / MULTIPOLYGON text whose rings may be unclosed; None if other."""
    tokens = _WKT_TOKEN_RE.findall(text.strip())
    if not tokens:
        return None
    tag = tokens[0].upper()
    pos = 1
    while pos < len(tokens) and tokens[pos].upper() in ("Z", "M", "ZM"):
        pos += 1
    if tag not in ("POLYGON", "MULTIPOLYGON"):
        return None

    def nested(i: int) -> tuple[Any, int]:
        if tokens[i] != "(":
            point = []
            while i < len(tokens) and tokens[i] not in (",", ")"):
                point.append(float(tokens[i]))
                i += 1
            return point, i
        items, i = [], i + 1
        while True:
            item, i = nested(i)
            items.append(item)
            if tokens[i] == ")":
                return items, i + 1
            if tokens[i] != ",":
                raise ValueError(tokens[i])
            i += 1

    try:
        body, end = nested(pos)
    except (ValueError, IndexError):
        return None
    if end != len(tokens):
        return None
    return [body] if tag == "POLYGON" else body


_NON_POLYGON_GEOJSON = {"Point", "MultiPoint", "LineString", "MultiLineString"}
_SHAPELY_CONSTRAINTS = {"Point", "MultiPoint", "LineString", "LinearRing", "MultiLineString"}


def _polygons_from_geojson(obj: dict, found: list | None = None
                           ) -> list[tuple[str | None, list[Any]]]:
    """The polygons of a GeoJSON object; point and line features go into ``found`` (embedded
    constraints) when it is given."""
    kind = obj.get("type")
    if kind == "FeatureCollection":
        features = obj.get("features")
        if not isinstance(features, (list, tuple)):
            raise DomainError("GeoJSON FeatureCollection has no 'features' list")
        if not features:
            raise DomainError("GeoJSON FeatureCollection is empty: no features")
        out = []
        for k, feat in enumerate(features):
            polys = _polygons_of_feature(feat, f"feature {k}", found)
            size = _feature_size(feat, f"feature {k}")
            multi = len(polys) > 1
            out += [
                (f"feature {k}, polygon {p}" if multi else f"feature {k}", rings, size)
                for p, rings in enumerate(polys)
            ]
        return out
    if kind == "Feature":
        size = _feature_size(obj, "the feature")
        return [(None, rings, size) for rings in _polygons_of_feature(obj, "the feature")]
    return [(None, rings) for rings in _polygons_of_geometry(obj, "the GeoJSON object", found)]


def _feature_size(feat: Any, where: str) -> float | None:
    """A feature's ``size`` property (the element size in its region), None when absent."""
    props = feat.get("properties") if isinstance(feat, dict) else None
    if not isinstance(props, dict) or props.get("size") is None:
        return None
    from quadfront.errors import SizeError

    v = props["size"]
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
    if not ok:
        raise SizeError(f"{where}: property 'size' must be a positive number, got {v!r}")
    return float(v)


def _polygons_of_feature(feat: Any, where: str, found: list | None = None) -> list[list[Any]]:
    if not isinstance(feat, dict) or feat.get("type") != "Feature":
        raise DomainError(f"{where} is not a GeoJSON Feature")
    if "geometry" not in feat:
        raise DomainError(f"{where} has no 'geometry' member")
    if feat["geometry"] is None:
        raise DomainError(f"{where} has no geometry (null)")
    geom = feat["geometry"]
    if found is not None and isinstance(geom, dict) and geom.get("type") in _NON_POLYGON_GEOJSON:
        from quadfront.embed import from_geojson

        props = feat.get("properties")
        found += from_geojson(geom, props if isinstance(props, dict) else {}, where, len(found))
        return []
    return _polygons_of_geometry(geom, where, found)


def _polygons_of_geometry(geom: Any, where: str, found: list | None = None) -> list[list[Any]]:
    """The polygons (each [exterior, hole, ...] coordinate lists) of a GeoJSON geometry."""
    if not isinstance(geom, dict):
        raise DomainError(f"{where}: geometry is not a GeoJSON object")
    kind = geom.get("type")
    if kind is None:
        raise DomainError(f"{where} has no 'type' member (not GeoJSON)")
    if kind in _NON_POLYGON_GEOJSON and found is not None and where != "the GeoJSON object":
        from quadfront.embed import from_geojson

        found += from_geojson(geom, {}, where, len(found))
        return []
    if kind in _NON_POLYGON_GEOJSON:
        raise DomainError(f"{where} is a {kind}; a domain needs Polygon or MultiPolygon geometry")
    if kind == "GeometryCollection":
        members = geom.get("geometries")
        if not isinstance(members, (list, tuple)):
            raise DomainError(f"{where}: GeometryCollection has no 'geometries' list")
        if not members:
            raise DomainError(f"{where} is an empty GeometryCollection")
        out = []
        for k, g in enumerate(members):
            out += _polygons_of_geometry(g, f"{where}, member {k}", found)
        return out
    if kind not in ("Polygon", "MultiPolygon"):
        raise DomainError(f"{where} has unknown GeoJSON type {kind!r}")
    coords = geom.get("coordinates")
    if not isinstance(coords, (list, tuple)):  # tuples: shapely.geometry.mapping's output
        raise DomainError(f"{where}: {kind} has no 'coordinates' list")
    if not coords:
        raise DomainError(f"{where} is an empty {kind}")
    polys = [coords] if kind == "Polygon" else coords
    for p, rings in enumerate(polys):
        if not isinstance(rings, (list, tuple)) or not rings:
            raise DomainError(f"{where}: polygon {p} of the {kind} is empty")
    return polys


def _polygons_from_shapely(geom: BaseGeometry, found: list | None = None
                           ) -> list[tuple[str | None, list[Any]]]:
    if geom.is_empty:
        raise DomainError(f"the geometry is empty ({geom.geom_type} EMPTY)")
    if isinstance(geom, Polygon):
        rings = [shapely.get_coordinates(geom.exterior)]
        rings += [shapely.get_coordinates(h) for h in geom.interiors]
        return [(None, rings)]
    if isinstance(geom, (MultiPolygon, GeometryCollection)):
        out = []
        for k, g in enumerate(geom.geoms):
            if found is not None and g.geom_type in _SHAPELY_CONSTRAINTS:
                from quadfront.embed import from_shapely

                found += from_shapely(g, f"member {k} of the {geom.geom_type}", len(found))
                continue
            if not isinstance(g, (Polygon, MultiPolygon, GeometryCollection)):
                raise DomainError(
                    f"member {k} of the {geom.geom_type} is a {g.geom_type}, not a polygon"
                )
            if g.is_empty:
                raise DomainError(f"member {k} of the {geom.geom_type} is empty")
            out += _polygons_from_shapely(g, found)
        return out
    raise DomainError(
        f"the geometry is a {geom.geom_type}; a domain needs a Polygon or MultiPolygon"
    )


def _polygons_from_lists(src: Any) -> list[tuple[str | None, list[Any]]]:
    depth, x = 0, src
    while isinstance(x, (list, tuple, np.ndarray)):
        if len(x) == 0:
            raise DomainError(
                "the coordinate list is empty" if depth == 0 else "a coordinate list is empty"
            )
        x, depth = x[0], depth + 1
    if depth == 2:
        return [(None, [src])]
    if depth == 3:
        return [(None, src)]
    if depth == 4:
        return [(None, p) for p in src]
    raise DomainError(
        "a coordinate list must be a list of (x, y), a list of rings [exterior, hole, ...]"
        " or a list of such polygons"
    )
