"""Tests of quadfront.domain: readers, cleaning, validation, conformity, helpers, examples."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
from shapely.geometry import GeometryCollection, LineString, MultiPolygon, Point, Polygon

from quadfront import examples
from quadfront.domain import Domain, Region, corner_angles, load, min_corner_angle
from quadfront.errors import DomainError, QuadfrontError

SQUARE = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
HOLE = [(0.25, 0.25), (0.75, 0.25), (0.75, 0.75), (0.25, 0.75)]


def signed_area(a: np.ndarray) -> float:
    c = a - a.mean(axis=0)
    return 0.5 * float(np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1]))


def geojson_polygon(*rings: list) -> dict:
    return {"type": "Polygon", "coordinates": [[list(p) for p in r] + [list(r[0])] for r in rings]}


def feature(geometry: dict | None, **props: object) -> dict:
    return {"type": "Feature", "properties": props, "geometry": geometry}


def assert_clean(domain: Domain) -> None:
    """The internals.md guarantees of a loaded domain."""
    for _, k, a in domain.rings():
        assert a.dtype == np.float64 and a.ndim == 2 and a.shape[1] == 2
        assert len(a) >= 3
        assert not np.array_equal(a[0], a[-1]), "rings are stored open"
        assert (np.hypot(*np.diff(np.vstack([a, a[:1]]), axis=0).T) > 0).all()
        assert (signed_area(a) > 0) == (k == 0), "exterior CCW, holes CW"
        assert shapely.LinearRing(a).is_simple
    for r in domain.regions:
        assert r.to_shapely().is_valid


def vertex_set(a: np.ndarray) -> set[tuple[float, float]]:
    return set(map(tuple, a.tolist()))


# --------------------------------------------------------------------------- readers


def test_list_of_points_is_one_exterior():
    d = load(SQUARE)
    assert len(d.regions) == 1 and d.regions[0].holes == ()
    assert d.area == pytest.approx(1.0)
    assert d.bounds == (0.0, 0.0, 1.0, 1.0)
    assert_clean(d)


def test_list_of_rings_gives_holes():
    d = load([SQUARE, HOLE])
    assert len(d.regions[0].holes) == 1
    assert d.area == pytest.approx(0.75)
    assert_clean(d)


def test_list_of_polygons_gives_regions():
    right = [(1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0)]
    d = load([[SQUARE, HOLE], [right]])
    assert [len(r.holes) for r in d.regions] == [1, 0]
    assert d.area == pytest.approx(1.75)


def test_numpy_array_input():
    d = load(np.array(SQUARE))
    assert d.area == pytest.approx(1.0)


def test_from_rings():
    d = Domain.from_rings(SQUARE, HOLE)
    assert d.area == pytest.approx(0.75)


def test_geojson_polygon_dict():
    d = load(geojson_polygon(SQUARE, HOLE))
    assert d.area == pytest.approx(0.75)
    assert len(d.regions[0].holes) == 1


def test_geojson_multipolygon_each_polygon_is_a_region():
    right = [(2.0, 0.0), (3.0, 0.0), (3.0, 1.0), (2.0, 1.0)]
    mp = {
        "type": "MultiPolygon",
        "coordinates": [
            geojson_polygon(SQUARE)["coordinates"],
            geojson_polygon(right)["coordinates"],
        ],
    }
    d = load(mp)
    assert len(d.regions) == 2
    assert d.area == pytest.approx(2.0)


def test_geojson_feature_and_collection():
    assert load(feature(geojson_polygon(SQUARE))).area == pytest.approx(1.0)
    right = [(1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0)]
    fc = {
        "type": "FeatureCollection",
        "features": [feature(geojson_polygon(SQUARE)), feature(geojson_polygon(right))],
    }
    d = load(fc)
    assert len(d.regions) == 2
    assert d.area == pytest.approx(2.0)


def test_geojson_collection_with_multipolygon_feature():
    a = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    b = [(2.0, 0.0), (3.0, 0.0), (3.0, 1.0), (2.0, 1.0)]
    c = [(4.0, 0.0), (5.0, 0.0), (5.0, 1.0), (4.0, 1.0)]
    mp = {
        "type": "MultiPolygon",
        "coordinates": [geojson_polygon(a)["coordinates"], geojson_polygon(b)["coordinates"]],
    }
    d = load({"type": "FeatureCollection", "features": [feature(mp), feature(geojson_polygon(c))]})
    assert len(d.regions) == 3


def test_geojson_with_z_is_flattened():
    poly = {"type": "Polygon", "coordinates": [[[x, y, 7.0] for x, y in SQUARE + SQUARE[:1]]]}
    assert load(poly).area == pytest.approx(1.0)


def test_wkt_string():
    d = load("POLYGON ((0 0, 1 0, 1 1, 0 1, 0 0), (0.25 0.25, 0.75 0.25, 0.75 0.75, 0.25 0.75))")
    assert d.area == pytest.approx(0.75)
    assert load(
        "multipolygon (((0 0, 1 0, 1 1, 0 0)), ((2 0, 3 0, 3 1, 2 0)))"
    ).area == pytest.approx(1.0)


def test_geojson_string():
    assert load(json.dumps(geojson_polygon(SQUARE))).area == pytest.approx(1.0)


def test_shapely_inputs():
    assert load(Polygon(SQUARE, [HOLE])).area == pytest.approx(0.75)
    right = Polygon([(1, 0), (2, 0), (2, 1), (1, 1)])
    assert (
        len(load(MultiPolygon([Polygon(SQUARE), Polygon([(3, 0), (4, 0), (4, 1)])])).regions) == 2
    )
    assert len(load(GeometryCollection([Polygon(SQUARE), right])).regions) == 2


def test_domain_is_returned_as_is():
    d = load(SQUARE)
    assert load(d) is d


@pytest.mark.parametrize("ext", [".geojson", ".json"])
def test_geojson_file(tmp_path, ext):
    p = tmp_path / f"d{ext}"
    p.write_text(json.dumps(geojson_polygon(SQUARE, HOLE)))
    assert load(p).area == pytest.approx(0.75)
    assert load(str(p)).area == pytest.approx(0.75)


@pytest.mark.parametrize("ext", [".wkt", ".txt"])
def test_wkt_file(tmp_path, ext):
    p = tmp_path / f"d{ext}"
    p.write_text("POLYGON ((0 0, 1 0, 1 1, 0 1, 0 0))\n")
    assert load(p).area == pytest.approx(1.0)


def test_unknown_extension_is_sniffed(tmp_path):
    p = tmp_path / "domain.data"
    p.write_text(json.dumps(geojson_polygon(SQUARE)))
    assert load(p).area == pytest.approx(1.0)
    q = tmp_path / "domain"
    q.write_text("POLYGON ((0 0, 1 0, 1 1, 0 1, 0 0))")
    assert load(q).area == pytest.approx(1.0)


def test_utf8_bom_file(tmp_path):
    p = tmp_path / "bom.geojson"
    p.write_bytes(b"\xef\xbb\xbf" + json.dumps(geojson_polygon(SQUARE)).encode())
    assert load(p).area == pytest.approx(1.0)


# --------------------------------------------------------------------------- bad input

BOWTIE = [(0, 0), (1, 1), (1, 0), (0, 1)]


@pytest.mark.parametrize(
    "src, match",
    [
        (BOWTIE, r"ring 0 \(exterior\) of region 0 crosses itself near \(0\.5, 0\.5\)"),
        # touching rings are valid (tests/test_touching.py); crossing or nesting passes are not
        (
            [(0, 0), (0.5, 0.5), (1, 1), (1, 0), (0.5, 0.5), (0, 1)],
            r"ring 0 \(exterior\) of region 0 crosses itself near \(0\.5, 0\.5\)",
        ),
        (
            [SQUARE, [(1, 0.2), (0.5, 0.2), (0.5, 0.6), (1, 0.6)]],
            r"ring 1 \(hole 0\) of region 0 touches the exterior along a segment near \(1, 0\.2\)",
        ),
        (
            [SQUARE, [(0.2, 0.2), (0.8, 0.8), (0.8, 0.2), (0.2, 0.8)]],
            r"ring 1 \(hole 0\) of region 0 crosses itself near \(0\.5, 0\.5\)",
        ),
        (
            [SQUARE, [(0.5, 0.5), (1.5, 0.5), (1.5, 0.6)]],
            r"ring 1 \(hole 0\) of region 0 crosses the exterior near",
        ),
        (
            [SQUARE, [(2, 2), (3, 2), (3, 3)]],
            r"ring 1 \(hole 0\) of region 0 lies outside the exterior near \(2, 2\)",
        ),
        (
            [SQUARE, [(0.1, 0.1), (0.5, 0.1), (0.5, 0.5)], [(0.2, 0.15), (0.6, 0.15), (0.6, 0.6)]],
            r"ring 2 \(hole 1\) of region 0 overlaps ring 1 \(hole 0\) near",
        ),
        (
            [SQUARE, [(0.1, 0.1), (0.9, 0.1), (0.9, 0.9)], [(0.5, 0.2), (0.8, 0.2), (0.8, 0.5)]],
            r"ring 2 \(hole 1\) of region 0 lies inside ring 1 \(hole 0\)",
        ),
        (
            [(0, 0), (1, 0), (float("nan"), 1)],
            r"ring 0 \(exterior\) of region 0 has a non-finite coordinate \(nan, 1\)",
        ),
        ([(0, 0), (1, 0), (1, float("inf"))], r"non-finite coordinate \(1, inf\) at vertex 2"),
        (
            [SQUARE, [(0.2, 0.2), (0.4, -np.inf), (0.3, 0.3)]],
            r"ring 1 \(hole 0\) of region 0 has a non-finite",
        ),
        ([(0, 0), (1, 0), ("a", 1)], r"non-numeric coordinate 'a' at vertex 2"),
        ([(0, 0), (1, 0), ("1", 1)], r"non-numeric coordinate '1' at vertex 2"),
        ([(0, 0), (1, 0), (None, 1)], r"non-numeric coordinate None at vertex 2"),
        ([(0, 0), (1, 0), (True, 1)], r"non-numeric coordinate True"),
        ([(0, 0), (1, 0), (1,)], r"vertex 2 has 1 coordinate\(s\), expected \(x, y\)"),
        ([(0, 0), (1, 0), 5], r"vertex 2 is not an \(x, y\) pair"),
        (
            [(0, 0), (1, 0), (1, 0), (0, 0)],
            r"ring 0 \(exterior\) of region 0 has fewer than three distinct points",
        ),
        ([(0, 0), (1, 1)], r"fewer than three distinct points"),
        ([(0, 0), (1, 0), (2, 0)], r"ring 0 \(exterior\) of region 0 encloses zero area"),
        ([(0, 0), (1, 0), (2, 0), (1, 0)], r"encloses zero area"),
        (
            [SQUARE, [(0.2, 0.2), (0.4, 0.4), (0.6, 0.6)]],
            r"ring 1 \(hole 0\) of region 0 encloses zero area",
        ),
        ([], r"coordinate list is empty"),
        ([SQUARE, []], r"coordinate list is empty|ring 1 \(hole 0\) of region 0"),
        ([1, 2, 3], r"coordinate list must be"),
        (3.5, r"cannot read a domain from a float"),
        (b"POLYGON EMPTY", r"bytes"),
    ],
)
def test_bad_rings(src, match):
    with pytest.raises(DomainError, match=match):
        load(src)


def test_messages_are_one_line_quadfront_errors():
    with pytest.raises(QuadfrontError) as info:
        load(BOWTIE)
    assert "\n" not in str(info.value)


def test_overlapping_regions():
    right = [(0.5, 0.0), (1.5, 0.0), (1.5, 1.0), (0.5, 1.0)]
    with pytest.raises(DomainError, match=r"region 1 overlaps region 0 near \(0\.75, 0\.5\)"):
        load([[SQUARE], [right]])


def test_region_inside_region_without_hole_overlaps():
    small = [(0.2, 0.2), (0.4, 0.2), (0.4, 0.4)]
    with pytest.raises(DomainError, match="region 1 overlaps region 0"):
        load([[SQUARE], [small]])


def test_duplicate_feature_overlaps():
    fc = {
        "type": "FeatureCollection",
        "features": [feature(geojson_polygon(SQUARE)), feature(geojson_polygon(SQUARE))],
    }
    with pytest.raises(DomainError, match="region 1 overlaps region 0"):
        load(fc)


def test_tiny_overlap_below_tolerance_is_accepted():
    # the right square pokes 1e-12 into the left one: relative overlap 1e-12 < 1e-9
    right = [(1.0 - 1e-12, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0 - 1e-12, 1.0)]
    d = load([[SQUARE], [right]])
    assert d.area == pytest.approx(2.0)


def test_error_names_the_feature_when_numbering_differs():
    a = [(0, 0), (1, 0), (1, 1), (0, 1)]
    b = [(2, 0), (3, 0), (3, 1), (2, 1)]
    mp = {
        "type": "MultiPolygon",
        "coordinates": [geojson_polygon(a)["coordinates"], geojson_polygon(b)["coordinates"]],
    }
    fc = {"type": "FeatureCollection", "features": [feature(mp), feature(geojson_polygon(BOWTIE))]}
    with pytest.raises(
        DomainError, match=r"ring 0 \(exterior\) of region 2 \(feature 1\) crosses itself"
    ):
        load(fc)


@pytest.mark.parametrize(
    "src, match",
    [
        ({"type": "Point", "coordinates": [0, 0]}, r"is a Point; a domain needs Polygon"),
        ({"type": "LineString", "coordinates": [[0, 0], [1, 1]]}, r"is a LineString"),
        (feature({"type": "MultiPoint", "coordinates": [[0, 0]]}), r"the feature is a MultiPoint"),
        (
            {
                "type": "FeatureCollection",
                "features": [
                    feature(geojson_polygon(SQUARE)),
                    feature({"type": "LineString", "coordinates": []}),
                ],
            },
            r"feature 1: the LineString has no coordinates",  # lines embed (quadfront.embed)
        ),
        ({"type": "Feature", "geometry": None}, r"the feature has no geometry \(null\)"),
        (
            {
                "type": "FeatureCollection",
                "features": [feature(geojson_polygon(SQUARE)), feature(None)],
            },
            r"feature 1 has no geometry \(null\)",
        ),
        ({"type": "Feature"}, r"has no 'geometry' member"),
        ({"type": "FeatureCollection", "features": []}, r"FeatureCollection is empty"),
        ({"type": "FeatureCollection"}, r"no 'features' list"),
        (
            {"type": "FeatureCollection", "features": [{"type": "Polygon"}]},
            r"feature 0 is not a GeoJSON Feature",
        ),
        ({"type": "GeometryCollection", "geometries": []}, r"empty GeometryCollection"),
        (
            {
                "type": "GeometryCollection",
                "geometries": [{"type": "Point", "coordinates": [0, 0]}],
            },
            r"the domain is empty: no polygons",  # a point beside polygons embeds in them
        ),
        ({"type": "Polygon", "coordinates": []}, r"is an empty Polygon"),
        ({"type": "MultiPolygon", "coordinates": []}, r"is an empty MultiPolygon"),
        ({"type": "MultiPolygon", "coordinates": [[]]}, r"polygon 0 of the MultiPolygon is empty"),
        ({"type": "Polygon"}, r"Polygon has no 'coordinates' list"),
        ({"type": "Circle", "coordinates": [0, 0]}, r"unknown GeoJSON type 'Circle'"),
        ({"coordinates": []}, r"has no 'type' member"),
        (
            {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, "x"], [0, 0]]]},
            r"non-numeric coordinate 'x'",
        ),
        (Point(0, 0), r"the geometry is a Point"),
        (LineString([(0, 0), (1, 1)]), r"the geometry is a LineString"),
        (Polygon(), r"the geometry is empty \(Polygon EMPTY\)"),
        (MultiPolygon(), r"empty"),
        (GeometryCollection(), r"empty"),
        (
            GeometryCollection([Polygon(SQUARE), Point(3, 3)]),
            r"embedded constraint 0 \(constraint_0\) leaves the domain near \(3, 3\)",
        ),
        ("POINT (1 2)", r"the geometry is a Point"),
        ("POLYGON EMPTY", r"empty"),
        ("POLYGON ((0 0, 1 0", r"malformed WKT"),
        ('{"type": "Polygon",', r"malformed JSON in the GeoJSON string"),
        ("   ", r"domain string is empty"),
        ("hello (world)", r"neither GeoJSON, WKT nor a path"),
    ],
)
def test_bad_geometry(src, match):
    with pytest.raises(DomainError, match=match):
        load(src)


def test_missing_file(tmp_path):
    with pytest.raises(DomainError, match=r"file not found: .*nope\.geojson"):
        load(tmp_path / "nope.geojson")
    with pytest.raises(DomainError, match=r"file not found"):
        load(str(tmp_path / "nope.wkt"))


def test_directory(tmp_path):
    with pytest.raises(DomainError, match=r"is a directory"):
        load(tmp_path)


@pytest.mark.parametrize("name", ["empty.geojson", "empty.wkt", "empty.txt", "blank.json"])
def test_empty_file(tmp_path, name):
    p = tmp_path / name
    p.write_text("" if "empty" in name else "  \n\t\n")
    with pytest.raises(DomainError, match=r"file is empty"):
        load(p)


def test_binary_file(tmp_path):
    p = tmp_path / "d.geojson"
    p.write_bytes(bytes(range(128, 256)))
    with pytest.raises(DomainError, match=r"cannot read .*not a text file"):
        load(p)


def test_unreadable_file(tmp_path):
    p = tmp_path / "d.geojson"
    p.write_text(json.dumps(geojson_polygon(SQUARE)))
    p.chmod(0)
    try:
        try:
            p.read_bytes()
        except PermissionError:
            with pytest.raises(DomainError, match=r"cannot read"):
                load(p)
        else:
            pytest.skip("running as root: permissions are not enforced")
    finally:
        p.chmod(0o644)


@pytest.mark.parametrize("ext", [".geojson", ".json", ".txt"])
def test_malformed_json_file(tmp_path, ext):
    p = tmp_path / f"bad{ext}"
    p.write_text('{"type": "Polygon", "coordinates": [[[0, 0], [1, 0]]')
    with pytest.raises(DomainError, match=r"malformed JSON in .*bad.* at line 1 column"):
        load(p)


def test_json_file_of_wrong_kind(tmp_path):
    p = tmp_path / "n.json"
    p.write_text("42")
    with pytest.raises(DomainError, match=r"holds a JSON int, not a GeoJSON object"):
        load(p)


def test_malformed_wkt_file(tmp_path):
    p = tmp_path / "bad.wkt"
    p.write_text("POLYGON ((0 0, 1 0, 1 1")
    with pytest.raises(DomainError, match=r"malformed WKT in .*bad\.wkt"):
        load(p)


def test_unknown_extension_unparseable(tmp_path):
    p = tmp_path / "domain.xyz"
    p.write_text("just some words")
    with pytest.raises(
        DomainError, match=r"unknown extension '\.xyz' and the content is neither GeoJSON nor WKT"
    ):
        load(p)


def test_example_unknown_name():
    with pytest.raises(DomainError, match=r"unknown example 'nope'; available: .*gear"):
        examples.path("nope")


# --------------------------------------------------------------------------- benign mess


def test_clockwise_exterior_and_ccw_hole_are_reoriented():
    d = load([SQUARE[::-1], HOLE])
    r = d.regions[0]
    assert signed_area(r.exterior) > 0 and signed_area(r.holes[0]) < 0
    assert d.area == pytest.approx(0.75)
    assert r.exterior[0].tolist() == [0.0, 1.0]  # the first vertex is kept when reversing
    assert r.holes[0][0].tolist() == [0.25, 0.25]


def test_closed_and_unclosed_rings_are_the_same():
    a = load(SQUARE)
    b = load(SQUARE + SQUARE[:1])
    c = load(SQUARE + SQUARE[:1] * 3)
    for d in (a, b, c):
        assert len(d.regions[0].exterior) == 4
        assert_clean(d)


def test_duplicate_consecutive_points_removed():
    messy = [(0, 0), (0, 0), (1, 0), (1, 0), (1, 0), (1, 1), (1, 1 + 1e-15), (0, 1), (0, 0)]
    d = load(messy)
    assert len(d.regions[0].exterior) == 4
    assert d.area == pytest.approx(1.0)


def test_collinear_points_removed():
    x = np.linspace(0, 1, 101)
    bottom = np.column_stack([x, np.zeros_like(x)])
    ring = np.vstack([bottom, [(1, 0.5), (1, 1), (0.5, 1), (0, 1), (0, 0.5)]])
    d = load(ring)
    assert vertex_set(d.regions[0].exterior) == vertex_set(np.array(SQUARE))
    assert d.area == pytest.approx(1.0)


def test_slightly_turning_points_are_kept():
    ring = [(0, 0), (0.5, 1e-6), (1, 0), (1, 1), (0, 1)]
    assert len(load(ring).regions[0].exterior) == 5


def test_collinear_junction_of_shared_curve_is_kept():
    # bottom rectangle's top edge carries the junction (1, 1) of the two upper squares
    bottom = [(0, 0), (2, 0), (2, 1), (1, 1), (0, 1)]
    left = [(0, 1), (1, 1), (1, 2), (0, 2)]
    right = [(1, 1), (2, 1), (2, 2), (1, 2)]
    d = load([[bottom], [left], [right]])
    assert (1.0, 1.0) in vertex_set(d.regions[0].exterior)
    assert_clean(d)


def test_junction_is_inserted_by_noding():
    bottom = [(0, 0), (2, 0), (2, 1), (0, 1)]  # no vertex at (1, 1)
    left = [(0, 1), (1, 1), (1, 2), (0, 2)]
    right = [(1, 1), (2, 1), (2, 2), (1, 2)]
    d = load([[bottom], [left], [right]])
    ext = d.regions[0].exterior
    assert ext.tolist() == [[0, 0], [2, 0], [2, 1], [1, 1], [0, 1]]
    assert_clean(d)


def test_exterior_domain_box_minus_shape():
    box = [(-2, -2), (2, -2), (2, 2), (-2, 2)]
    d = load([box, np.array(circle(0.5, 40))])
    assert d.area == pytest.approx(16 - np.pi * 0.25, rel=1e-2)
    assert_clean(d)


def circle(r: float, n: int) -> list[tuple[float, float]]:
    t = 2 * np.pi * np.arange(n) / n
    return list(zip(r * np.cos(t), r * np.sin(t)))


@pytest.mark.parametrize("offset", [1e7, -3e7])
def test_large_offset(offset):
    ring = np.array(circle(1.0, 64)) + offset
    hole = np.array(circle(0.3, 32))[::-1] * 1.0 + offset  # CCW hole: reoriented
    messy = np.vstack([ring, ring[:1], ring[:1]])  # closed, with a duplicate
    d = load([messy, hole])
    assert_clean(d)
    assert len(d.regions[0].exterior) == 64 and len(d.regions[0].holes[0]) == 32
    exact = 0.5 * 64 * np.sin(2 * np.pi / 64) - 0.5 * 32 * np.sin(2 * np.pi / 32) * 0.09
    assert d.area == pytest.approx(exact, rel=1e-6)


def test_large_offset_collinear_and_shared():
    off = 1e7
    x = np.linspace(0, 1, 11)
    bottom = np.column_stack([x, np.zeros_like(x)]) + off
    left = np.vstack([bottom, [(1 + off, 1 + off), (off, 1 + off)]])
    right = np.array([(1, 0), (2, 0), (2, 1), (1, 1)]) + off
    d = load([[left], [right]])
    assert_clean(d)
    assert d.area == pytest.approx(2.0, rel=1e-6)
    assert len(d.regions[0].exterior) <= 13


@pytest.mark.parametrize("scale", [1e-6, 1e-9, 1e6])
def test_tiny_and_huge_scales(scale):
    ring = np.array([(0, 0), (0, 0), (1, 0), (2, 0), (2, 1), (0, 1)], dtype=float) * scale
    hole = np.array([(0.5, 0.25), (0.75, 0.25), (0.75, 0.5)]) * scale
    d = load([ring[::-1], hole])
    assert_clean(d)
    assert len(d.regions[0].exterior) == 4
    assert d.area == pytest.approx((2 - 0.03125) * scale**2, rel=1e-9)


def test_tiny_scale_errors_are_still_found():
    with pytest.raises(DomainError, match="crosses itself near"):
        load(np.array(BOWTIE, dtype=float) * 1e-6)
    with pytest.raises(DomainError, match="lies outside the exterior"):
        load([np.array(SQUARE) * 1e-6, np.array(HOLE) * 1e-6 + 1e-6])


def test_tiny_scale_shared_vertices():
    s = 1e-6
    lower, upper = sine_split(41, noise=1e-14)
    d = load([[lower * s], [upper * s]])
    assert_clean(d)
    assert len(shared_coords(d)) == 41
    assert d.area == pytest.approx(2 * s * s)
    left = np.array([(0, 0), (1, 0), (1, 0.25), (1, 1), (0, 1)]) * s
    right = np.array([(1, 0), (2, 0), (2, 1), (1, 1)]) * s
    d = load([[left], [right]])
    assert (0.25 * s in d.regions[1].exterior[:, 1]) and len(d.regions[1].exterior) == 5


def test_coarser_side_of_a_curved_shared_boundary_overlaps():
    # every other vertex on one side: its chords cut into the other region
    lower, upper = sine_split(41, upper_step=2)
    with pytest.raises(DomainError, match=r"region 1 overlaps region 0 near .* \(common area"):
        load([[lower], [upper]])


def test_input_arrays_are_not_modified_and_stored_read_only():
    ring = np.array(SQUARE[::-1], dtype=float)
    before = ring.copy()
    d = load(ring)
    assert np.array_equal(ring, before) and ring.flags.writeable
    with pytest.raises(ValueError):
        d.regions[0].exterior[0, 0] = 5.0


def test_negative_zero_is_normalised():
    d = load([(-0.0, 0.0), (1.0, -0.0), (1.0, 1.0), (0.0, 1.0)])
    assert not np.signbit(d.regions[0].exterior).any()


# --------------------------------------------------------------------------- conformity


def sine_split(n: int, upper_step: int = 1, noise: float = 0.0):
    x = np.linspace(0.0, 2.0, n)
    curve = np.column_stack([x, 0.5 + 0.15 * np.sin(np.pi * x)])
    lower = np.vstack([[(0.0, 0.0), (2.0, 0.0)], curve[::-1]])
    top = curve[::upper_step] + np.random.default_rng(1).normal(
        scale=noise, size=curve[::upper_step].shape
    )
    upper = np.vstack([top, [(2.0, 1.0), (0.0, 1.0)]])
    return lower, upper


def shared_coords(d: Domain) -> set[tuple[float, float]]:
    a, b = (vertex_set(r.exterior) for r in d.regions)
    return a & b


def test_two_regions_share_identical_vertices():
    lower, upper = sine_split(41)
    d = load([[lower], [upper]])
    assert_clean(d)
    assert len(shared_coords(d)) == 41
    assert d.area == pytest.approx(2.0)


def test_near_coincident_vertices_are_snapped_bitwise():
    lower, upper = sine_split(41, noise=1e-13)
    d = load([[lower], [upper]])
    assert len(shared_coords(d)) == 41
    a, b = d.regions
    lower_curve = a.exterior[2:][::-1]
    upper_curve = b.exterior[:41]
    assert np.array_equal(lower_curve, upper_curve)  # bitwise identical


def test_vertex_on_other_region_edge_is_inserted():
    # straight shared edge: the left square has extra vertices along x = 1
    left = [(0, 0), (1, 0), (1, 0.25), (1, 0.6), (1, 1), (0, 1)]
    right = [(1, 0), (2, 0), (2, 1), (1, 1)]
    d = load([[left], [right]])
    assert {(1.0, 0.25), (1.0, 0.6)} <= vertex_set(d.regions[1].exterior)
    assert {(1.0, 0.25), (1.0, 0.6)} <= vertex_set(d.regions[0].exterior)  # kept though collinear
    assert_clean(d)


def test_hole_filled_by_another_region_is_conformal():
    octagon = np.array(circle(0.25, 8)) + 0.5
    mids = 0.5 * (octagon + np.roll(octagon, -1, axis=0))
    fine = np.empty((16, 2))
    fine[0::2], fine[1::2] = octagon, mids  # the inclusion also has the edge midpoints
    d = load([[SQUARE, octagon], [fine]])
    assert_clean(d)
    hole = d.regions[0].holes[0]
    assert len(hole) == 16
    assert vertex_set(hole) == vertex_set(d.regions[1].exterior)
    assert d.area == pytest.approx(1.0)


def test_inclusion_with_identical_rings():
    inner = [(0.25, 0.25), (0.75, 0.25), (0.75, 0.75), (0.25, 0.75)]
    d = load([[SQUARE, inner], [inner]])
    assert d.area == pytest.approx(1.0)
    assert vertex_set(d.regions[0].holes[0]) == vertex_set(d.regions[1].exterior)


def test_regions_touching_at_a_point_are_fine():
    other = [(1, 1), (2, 1), (2, 2), (1, 2)]
    assert load([[SQUARE], [other]]).area == pytest.approx(2.0)


def test_large_shared_curve():
    """(its speed: `quadfront bench micro --only load_shared_50k`)"""
    lower, upper = sine_split(50_001, noise=1e-13)
    d = load([[lower], [upper]])
    assert len(shared_coords(d)) == 50_001
    y = np.linspace(0.0, 1.0, 50_001)
    left = np.vstack([[(0.0, 0.0)], np.column_stack([np.ones_like(y), y]), [(0.0, 1.0)]])
    right = [(1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0)]
    d = load([[left], [right]])
    assert len(d.regions[1].exterior) == 50_003  # every vertex of the straight side inserted
    assert len(shared_coords(d)) == 50_001


# --------------------------------------------------------------------------- helpers


def test_rings_and_counts():
    d = load([[SQUARE, HOLE], [[(1, 0), (2, 0), (2, 1), (1, 1)]]])
    rings = d.rings()
    assert [(r, k) for r, k, _ in rings] == [(0, 0), (0, 1), (1, 0)]
    assert d.n_vertices == sum(len(a) for _, _, a in rings) == 12


def test_normalized_and_back():
    ring = np.array([(10, 20), (14, 20), (14, 22), (10, 22)], dtype=float)
    d = load([ring, ring.mean(axis=0) + 0.5 * (ring - ring.mean(axis=0))])
    dn, center, scale = d.normalized()
    assert np.allclose(center, [12, 21]) and scale == 4.0
    xmin, ymin, xmax, ymax = dn.bounds
    assert max(xmax - xmin, ymax - ymin) == pytest.approx(1.0)
    assert dn.area == pytest.approx(d.area / 16)
    back = dn.denormalize(dn.regions[0].exterior)
    assert np.allclose(back, d.regions[0].exterior)
    assert np.allclose(d.denormalize(dn.regions[0].holes[0], center, scale), d.regions[0].holes[0])
    with pytest.raises(ValueError):
        d.denormalize([[0.0, 0.0]])


def test_normalized_keeps_shared_vertices_bitwise():
    lower, upper = sine_split(41, noise=1e-13)
    d = load([[lower + 1e6], [upper + 1e6]])
    dn, _, _ = d.normalized()
    assert len(shared_coords(dn)) == 41


def test_to_shapely_and_geojson_round_trip():
    d = load([SQUARE, HOLE])
    g = d.to_shapely()
    assert isinstance(g, Polygon) and g.area == pytest.approx(0.75)
    two = load([[SQUARE], [[(1, 0), (2, 0), (2, 1), (1, 1)]]])
    assert isinstance(two.to_shapely(), MultiPolygon)
    gj = two.to_geojson()
    assert gj["type"] == "FeatureCollection" and len(gj["features"]) == 2
    assert gj["features"][1]["properties"] == {"region": 1}
    again = load(json.loads(json.dumps(gj)))
    for r1, r2 in zip(two.regions, again.regions):
        assert np.array_equal(r1.exterior, r2.exterior)


def test_corner_angles():
    d = load([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
    angles = corner_angles(d.regions[0].exterior)
    assert np.allclose(sorted(angles), [90, 90, 90, 90, 90, 270])
    assert min_corner_angle(d) == pytest.approx(90.0)
    tri = load([(0, 0), (1, 0), (0, 0.1)])
    assert min_corner_angle(tri) == pytest.approx(np.degrees(np.arctan(0.1)))


def test_hole_angles_seen_from_the_domain():
    d = load([SQUARE, HOLE])
    assert np.allclose(corner_angles(d.regions[0].holes[0]), 270.0)


def test_region_constructor_checks_shape():
    with pytest.raises(DomainError, match=r"\(n, 2\)"):
        Region(np.zeros((3, 3)))


# --------------------------------------------------------------------------- examples

EXPECTED = {
    "square_hole": (1, [1]),
    "l_shape": (1, [0]),
    "gear": (1, [1]),
    "two_regions": (2, [0, 0]),
    "text": (4, [1, 0, 1, 1]),
    "airfoil_box": (1, [1]),
    "plate_crack": (1, [1]),
}


def test_example_names():
    assert set(EXPECTED) <= set(examples.names())
    assert examples.path("gear") == examples.path("gear.geojson")
    assert examples.path("gear").is_file()


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_examples_load_valid(name):
    d = load(examples.path(name))
    assert_clean(d)
    n_regions, holes = EXPECTED[name]
    assert len(d.regions) == n_regions
    assert [len(r.holes) for r in d.regions] == holes
    assert d.area > 0
    # the files are already clean: loading changes nothing
    raw = json.loads(examples.path(name).read_text())
    for f, r in zip(raw["features"], d.regions):
        assert np.array_equal(np.array(f["geometry"]["coordinates"][0][:-1]), r.exterior)


def test_example_areas():
    assert load(examples.path("l_shape")).area == pytest.approx(3.0)
    assert load(examples.path("two_regions")).area == pytest.approx(2.0)
    sq = load(examples.path("square_hole")).area
    assert sq == pytest.approx(1 - np.pi / 16, rel=2e-3)


def test_two_regions_example_is_conformal():
    d = load(examples.path("two_regions"))
    assert len(shared_coords(d)) == 41


def test_examples_are_regenerated_identically(tmp_path):
    pytest.importorskip("matplotlib")
    from quadfront.examples import make_examples

    make_examples.main([str(tmp_path)])
    for name in EXPECTED:
        fresh = tmp_path / f"{name}.geojson"
        if name == "text":  # depends on matplotlib's font rendering version: compare the shape
            a, b = load(fresh), load(examples.path(name))
            assert [len(r.holes) for r in a.regions] == [len(r.holes) for r in b.regions]
            assert a.area == pytest.approx(b.area, rel=1e-3)
        else:
            assert fresh.read_bytes() == examples.path(name).read_bytes(), name


# --------------------------------------------------------------------------- more readers


def test_unclosed_wkt_rings_are_accepted(tmp_path):
    assert load("POLYGON ((0 0, 1 0, 1 1, 0 1))").area == pytest.approx(1.0)
    d = load("MULTIPOLYGON Z (((0 0 1, 1 0 1, 1 1 1)), ((2 0 0, 3 0 0, 3 1 0)))")
    assert len(d.regions) == 2 and d.area == pytest.approx(1.0)
    p = tmp_path / "open.wkt"
    p.write_text("POLYGON ((0 0, 1 0, 1 1, 0 1), (0.25 0.25, 0.75 0.25, 0.75 0.75))")
    assert load(p).area == pytest.approx(1.0 - 0.125)


def test_short_wkt_ring_is_reported_as_a_ring_problem():
    with pytest.raises(DomainError, match=r"ring 0 \(exterior\) of region 0 has fewer than three"):
        load("POLYGON ((0 0, 1 0, 0 0))")


def test_unclosed_geojson_ring_is_accepted():
    poly = {"type": "Polygon", "coordinates": [[list(p) for p in SQUARE]]}
    assert load(poly).area == pytest.approx(1.0)


def test_mixed_2d_and_3d_positions():
    ring = [[0, 0], [1, 0, 5.0], [1, 1], [0, 1, 2.0]]
    assert load(ring).area == pytest.approx(1.0)


def test_hole_outside_touching_the_exterior():
    with pytest.raises(
        DomainError, match=r"lies outside the exterior, touching it near \(1, 0\.5\)"
    ):
        load([SQUARE, [(1, 0.5), (1.5, 0.5), (1.5, 1.5), (1, 1.5)]])


def test_bad_region_entry():
    with pytest.raises(DomainError, match=r"region 1 is not a non-empty list of rings"):
        load([[SQUARE], []])
