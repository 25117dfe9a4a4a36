"""Size fields (quadfront.sizing): the meshes follow them, through the API and the CLI.

Element size is measured as sqrt(quad area); every mesh is validated against its domain.
A field the mesher ignored gives the far-field size everywhere, so each size test fails then.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely

import quadfront
from quadfront import io, sizing
from quadfront.cli import main
from quadfront.errors import OptionError, SizeError


def sqrt_area(m) -> np.ndarray:
    p = m.points[m.quads]
    x, y = p[..., 0], p[..., 1]
    return np.sqrt(0.5 * np.abs((x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y).sum(1)))


def centroids(m) -> np.ndarray:
    return m.points[m.quads].mean(axis=1)


def checked(m) -> None:
    assert m.validate() == []
    assert m.quality()["sj_mean"] >= 0.9


SQUARE = shapely.box(0, 0, 1, 1)
L_SHAPE = shapely.Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])

DISTANCE_CASES = {
    # a point inside a square: its fine zone needs fronts of its own (sizing.bands)
    "square-point": (SQUARE, {"type": "distance", "points": [[0.3, 0.6]], "h_min": 0.005,
                              "h_max": 0.05, "dist_min": 0.02, "dist_max": 0.2}),
    # a polyline across an L-shaped plate
    "L-curve": (L_SHAPE, {"type": "distance", "curves": [[[0.3, 0.3], [1.5, 0.5]]],
                          "h_min": 0.02, "h_max": 0.1, "dist_min": 0.05, "dist_max": 0.4}),
    # the re-entrant corner of the L: refined from the boundary
    "L-corner": (L_SHAPE, {"type": "distance", "points": [[1.0, 1.0]], "h_min": 0.01,
                           "h_max": 0.1, "dist_min": 0.05, "dist_max": 0.5}),
}


@pytest.mark.parametrize("name", list(DISTANCE_CASES))
def test_distance_field_sizes_near_and_far(name):
    domain, spec = DISTANCE_CASES[name]
    m = quadfront.mesh(domain, size=spec)
    checked(m)
    f = sizing.field(spec)
    c = centroids(m)
    d = f.distance(c[:, 0], c[:, 1])
    h = sqrt_area(m)
    near, far = d <= f.dist_min, d >= f.dist_max
    assert near.sum() >= 10 and far.sum() >= 10
    assert abs(h[near].mean() / f.h_min - 1) <= 0.2
    assert abs(h[far].mean() / f.h_max - 1) <= 0.2


def test_a_fine_spot_in_a_narrow_strip_gets_its_size():
    """A point 6.5 h_min from the walls of a strip: no regular level curve fits there, a
    fallback one does (sizing.bands); without it the quads there were 2.5 h_min."""
    spec = {"type": "distance", "points": [[0.5, 0.065]], "h_min": 0.01, "h_max": 0.05,
            "dist_min": 0.02, "dist_max": 0.2}
    m = quadfront.mesh(shapely.box(0, 0, 1, 0.13), size=spec)
    checked(m)
    f = sizing.field(spec)
    c = centroids(m)
    near = f.distance(c[:, 0], c[:, 1]) <= f.dist_min
    assert near.sum() >= 8
    assert abs(sqrt_area(m)[near].mean() / f.h_min - 1) <= 0.2


def test_an_interior_fine_spot_is_cut_into_bands_that_map_back_to_the_region():
    _, spec = DISTANCE_CASES["square-point"]
    m = quadfront.mesh(SQUARE, size=spec)
    assert len(m.seeds.loops) > 1          # pieces around the point, one region for the user
    assert set(np.unique(m.region).tolist()) == {0}
    assert set(np.unique(m.boundary_tag).tolist()) == {"outer"}


def test_callable_field_is_followed():
    def h(x, y):
        return 0.02 + 0.1 * x

    m = quadfront.mesh(shapely.box(0, 0, 1, 0.5), size=h)
    checked(m)
    c, s = centroids(m), sqrt_area(m)
    for lo, hi in ((0.0, 0.2), (0.4, 0.6), (0.8, 1.0)):
        band = (c[:, 0] >= lo) & (c[:, 0] < hi)
        expect = h(0.5 * (lo + hi), 0.0)
        assert abs(s[band].mean() / expect - 1) <= 0.25, (lo, s[band].mean(), expect)


def test_callable_that_is_not_vectorised_is_called_point_by_point():
    import math

    m = quadfront.mesh(shapely.box(0, 0, 1, 1), size=lambda x, y: 0.05 + 0.05 * math.sin(x))
    checked(m)
    assert m.info["size_min"] == pytest.approx(0.05, rel=0.05)


def test_grid_field_from_npz(tmp_path: Path):
    x = np.linspace(0.0, 2.0, 21)
    y = np.linspace(0.0, 1.0, 11)
    X, _ = np.meshgrid(x, y)
    h = np.where(X < 1.0, 0.04, 0.12)   # graded by the mesher across x = 1
    np.savez(tmp_path / "bg.npz", x=x, y=y, h=h)
    m = quadfront.mesh(shapely.box(0, 0, 2, 1), size=str(tmp_path / "bg.npz"))
    checked(m)
    c, s = centroids(m), sqrt_area(m)
    assert abs(s[c[:, 0] < 0.7].mean() / 0.04 - 1) <= 0.2
    assert abs(s[c[:, 0] > 1.7].mean() / 0.12 - 1) <= 0.25
    assert sizing.Grid.read(tmp_path / "bg.npz")(np.array([1.5]), np.array([0.5]))[0] == 0.12


def two_boxes(a: float, c: float, h: float, size: float | None) -> dict:
    """[0, a] x [0, h] (with the property size) and [a, c] x [0, h], sharing x = a."""
    def box(x0, x1, props):
        ring = [[x0, 0], [x1, 0], [x1, h], [x0, h], [x0, 0]]
        return {"type": "Feature", "properties": props,
                "geometry": {"type": "Polygon", "coordinates": [ring]}}
    return {"type": "FeatureCollection",
            "features": [box(0, a, {"size": size}), box(a, c, {})]}


def test_per_region_size_from_a_geojson_property():
    gj = two_boxes(1, 3, 1, 0.05)
    assert quadfront.load(gj).regions[0].size == 0.05
    m = quadfront.mesh(gj, size=0.2)
    assert m.validate() == []
    s, c = sqrt_area(m), centroids(m)
    assert abs(s[m.region == 0].mean() / 0.05 - 1) <= 0.2
    assert s[(m.region == 1) & (c[:, 0] > 2.5)].mean() > 2 * 0.05   # the other region coarser
    # a region's own size replaces the plain size there, coarser too
    coarse = quadfront.mesh(two_boxes(4, 5, 4, 0.4), size=0.1)
    assert coarse.validate() == []
    s, c = sqrt_area(coarse), centroids(coarse)
    # (the fronts leave the fine shared side with its spacing and coarsen as they go)
    assert s[(coarse.region == 0) & (c[:, 0] < 2)].mean() > 2 * 0.1
    assert abs(s[coarse.region == 1].mean() / 0.1 - 1) <= 0.2


@pytest.mark.parametrize("bad", ["x", -1, 0, True])
def test_bad_region_size_is_refused(bad):
    gj = {"type": "Feature", "properties": {"size": bad},
          "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 0]]]}}
    with pytest.raises(SizeError, match="property 'size' must be a positive number"):
        quadfront.load(gj)


def test_cli_size_field(capsys, tmp_path: Path):
    spec = DISTANCE_CASES["square-point"][1]
    (tmp_path / "f.json").write_text(json.dumps([spec]))
    out = tmp_path / "m.vtu"
    code = main(["mesh", "POLYGON((0 0,1 0,1 1,0 1,0 0))", "--size-field",
                 str(tmp_path / "f.json"), "-o", str(out), "--json"])
    rep = json.loads(capsys.readouterr().out)
    assert code == 0
    points, quads, _ = io.read(out)
    assert rep["quads"] == len(quads)
    p = points[quads]
    x, y = p[..., 0], p[..., 1]
    s = np.sqrt(0.5 * np.abs((x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y).sum(1)))
    c = p.mean(axis=1)
    near = np.hypot(c[:, 0] - 0.3, c[:, 1] - 0.6) <= spec["dist_min"]
    assert abs(s[near].mean() / spec["h_min"] - 1) <= 0.2
    assert quadfront.check(points, quads, SQUARE) == []
    # with --size the smaller of the two: the field's far size 0.05 capped at 0.03
    code = main(["mesh", "POLYGON((0 0,1 0,1 1,0 1,0 0))", "--size-field",
                 str(tmp_path / "f.json"), "--size", "0.03", "--json"])
    assert code == 0 and json.loads(capsys.readouterr().out)["quads"] > 1.5 * rep["quads"]


def test_max_elements_counts_against_the_field(capsys, tmp_path: Path):
    spec = DISTANCE_CASES["square-point"][1]
    (tmp_path / "f.json").write_text(json.dumps(spec))
    m = quadfront.mesh(SQUARE, size=spec)
    estimate = sizing.resolve(spec, quadfront.load(SQUARE)).count(SQUARE)
    assert 0.5 < estimate / len(m.quads) < 2.0
    # a limit the plain far-field size (0.05: ~400 quads) would pass
    code = main(["mesh", "POLYGON((0 0,1 0,1 1,0 1,0 0))", "--size-field",
                 str(tmp_path / "f.json"), "--max-elements", "500"])
    err = capsys.readouterr().err
    assert code == 2 and "the size field would give about" in err
    assert len(err.strip().splitlines()) == 1
    with pytest.raises(SizeError, match="limit 500"):
        quadfront.mesh(SQUARE, size=spec, max_elements=500)


@pytest.mark.parametrize("spec, match", [
    ({"type": "box"}, "unknown size field type"),
    ({"type": "distance", "points": [[0, 0]], "h_min": 1, "h_max": 2}, "needs dist_min"),
    ({"type": "distance", "points": [[0, 0]], "h_min": -1, "h_max": 2, "dist_min": 0,
      "dist_max": 1}, "h_min must be a positive"),
    ({"type": "distance", "points": [[0, 0]], "h_min": 3, "h_max": 2, "dist_min": 0,
      "dist_max": 1}, "must not exceed"),
    ({"type": "distance", "h_min": 1, "h_max": 2, "dist_min": 0, "dist_max": 1},
     "needs 'points' or 'curves'"),
    ({"type": "grid"}, "needs \"file\""),
    ([], "empty list"),
])
def test_bad_field_specs_are_refused(spec, match):
    with pytest.raises(SizeError, match=match):
        quadfront.mesh(SQUARE, size=spec)


def test_bad_fields_are_one_line_errors(capsys, tmp_path: Path):
    np.savez(tmp_path / "bad.npz", x=np.arange(3.0), h=np.ones((2, 3)))
    (tmp_path / "g.json").write_text('{"type": "grid", "file": "bad.npz"}')
    (tmp_path / "broken.json").write_text("{")
    for path, match in ((tmp_path / "g.json", "lacks the array(s) y"),
                        (tmp_path / "broken.json", "malformed JSON"),
                        (tmp_path / "missing.json", "cannot read the size field")):
        assert main(["mesh", "l_shape", "--size-field", str(path)]) == 2
        err = capsys.readouterr().err
        assert match in err and len(err.strip().splitlines()) == 1
    with pytest.raises(SizeError, match=r"gives -1 at \("):
        quadfront.mesh(SQUARE, size=lambda x, y: -1.0 + 0 * x)
    with pytest.raises(OptionError, match="gradation must be a number above 1"):
        quadfront.mesh(SQUARE, size=0.1, gradation=1.0)


def test_distance_grid_sampling_matches_brute_force():
    f = sizing.Distance(points=[[0.31, 0.7]], curves=[[[0.1, 0.1], [0.8, 0.35], [0.9, 0.9]]],
                        h_min=0.01, h_max=1.0, dist_min=0.0, dist_max=1.0)
    lo, cell, nx, ny = np.array([-0.05, -0.05]), 0.01, 111, 111
    X, Y = np.meshgrid(lo[0] + cell * np.arange(nx), lo[1] + cell * np.arange(ny))
    exact = f(X, Y)                                   # brute force over the segments
    sampled = f.sample(lo, cell, nx, ny)              # the grid kernel
    assert np.abs(sampled - exact).max() <= 0.3 * cell * (f.h_max - f.h_min) / f.dist_max


def test_spread_sizes_matches_a_numpy_reference():
    rng = np.random.default_rng(3)
    pts = rng.random((20, 2))
    sz = 0.01 + 0.1 * rng.random(20)
    cell, g = 0.02, 0.3
    n = 51
    SG = np.full((n, n), 0.5)
    sizing.spread_sizes(SG, np.array([0.0, 0.0, 1 / cell, cell, g, 0.5]), pts, sz)
    X, Y = np.meshgrid(cell * np.arange(n), cell * np.arange(n))
    # the seeds land on their nearest node; the 8-neighbour chamfer distance lies between the
    # Euclidean one and 1 / cos(22.5 deg) times it
    node = np.rint(pts / cell) * cell
    d = np.hypot(X[..., None] - node[:, 0], Y[..., None] - node[:, 1])
    lower = np.minimum(0.5, (sz + g * d).min(axis=-1))
    upper = np.minimum(0.5, (sz + g * d / np.cos(np.pi / 8)).min(axis=-1))
    assert np.all(SG >= lower - 1e-12) and np.all(SG <= upper + 1e-12)


def test_points_added_on_a_shared_edge_are_the_same_on_both_sides():
    gj = two_boxes(1, 2, 1, None)
    spec = {"type": "distance", "points": [[1.0, 0.5]], "h_min": 0.01, "h_max": 0.2,
            "dist_min": 0.02, "dist_max": 0.5}
    dom = quadfront.load(gj)
    s = sizing.resolve(spec, dom)
    rings = [(r, j, ring) for r, j, ring in dom.rings()]
    out, added = sizing.subdivide(rings, s)
    assert added.any() and sum(len(x) for _, _, x in out) > sum(len(x) for _, _, x in rings)
    on_edge = [set(map(tuple, x[np.isclose(x[:, 0], 1.0)].tolist())) for _, _, x in out]
    assert on_edge[0] == on_edge[1] and len(on_edge[0]) > 10
    m = quadfront.mesh(gj, size=spec)
    assert m.validate() == []
    shared = m.boundary_edges[m.boundary_tag == "shared"]
    e = m.points[shared[:, 1]] - m.points[shared[:, 0]]
    assert np.hypot(e[:, 0], e[:, 1]).min() < 0.02      # the shared curve follows the field


def test_uniform_size_adds_no_points():
    dom = quadfront.load(L_SHAPE)
    rings = dom.rings()
    assert sizing.resolve(0.1, dom).uniform
    assert sizing.resolve(0.1, dom).grid is None
    assert sum(len(x) for _, _, x in rings) == sum(len(r) for r in dom.regions[0].rings)


@pytest.mark.parametrize("d", [0.25, 0.5, 1.0, 2.0, 5.0, 10.0])
def test_default_curvature_gives_holes_a_ring_of_elements(d):
    h = 1.0
    w = max(12.0, 3 * d)
    plate = shapely.box(-w / 2, -w / 2, w / 2, w / 2).difference(
        shapely.Point(0, 0).buffer(d / 2, quad_segs=128))
    m = quadfront.mesh(plate, size=h)
    assert m.validate() == []
    edges = int((m.boundary_tag == "hole").sum())
    # 20 per turn where the size allows (d >= h), never fewer than 12, at most pi d / h + 2
    assert edges >= (20 if 1.0 <= d <= 5.0 else 12)
    assert edges <= max(24, np.pi * d / h) * 1.1 + 2


def test_elements_per_turn_option():
    plate = shapely.box(-3, -3, 3, 3).difference(shapely.Point(0, 0).buffer(0.5, quad_segs=128))
    fine = quadfront.mesh(plate, size=0.5, elements_per_turn=120)
    assert fine.validate() == []
    assert (fine.boundary_tag == "hole").sum() >= 120
    off = quadfront.mesh(plate, size=0.5, elements_per_turn=0)
    assert (off.boundary_tag == "hole").sum() < 20
    with pytest.raises(OptionError, match="elements_per_turn"):
        quadfront.mesh(plate, size=0.5, elements_per_turn=-1)


def test_hold_size_keeps_a_converging_front_near_the_size(capsys, tmp_path: Path):
    """A disc's rows shrink as its front closes in (interior quads about 0.7 h); with
    hold_size they stay near h, so the same disc takes fewer quads."""
    from quadfront.bench.runner import interior_size

    disc = shapely.Point(0, 0).buffer(12.0, quad_segs=64)
    plain = quadfront.mesh(disc, size=1.0)
    held = quadfront.mesh(disc, size=1.0, hold_size=True)
    for m in (plain, held):
        checked(m)
    dom = quadfront.load(disc)
    assert interior_size(dom, plain.points, plain.quads, 1.0) < 0.76     # measured 0.71
    assert interior_size(dom, held.points, held.quads, 1.0) > 0.79       # measured 0.83
    assert len(held.quads) < 0.9 * len(plain.quads)
    out = tmp_path / "held.vtu"    # the CLI's flag is the same option
    wkt = shapely.to_wkt(disc, rounding_precision=17)
    assert main(["mesh", wkt, "--size", "1", "--hold-size", "-o", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["quads"] == len(held.quads)
    points, quads, _ = io.read(out)
    assert quadfront.check(points, quads, shapely.from_wkt(wkt)) == []


def test_gradation_bounds_the_growth_away_from_a_fine_spot():
    spec = {"type": "distance", "points": [[0.0, 0.0]], "h_min": 0.01, "h_max": 0.5,
            "dist_min": 0.0, "dist_max": 0.1}     # a cliff: the gradation sets the slope
    dom = quadfront.load(shapely.box(0, 0, 2, 2))
    for g in (1.2, 1.5, 2.0):
        s = sizing.resolve(spec, dom, gradation=g)
        x = np.linspace(0.2, 1.5, 50)
        hx = s.at(np.c_[x, 0 * x])
        assert np.all(np.diff(hx) <= sizing.slope(g) * np.diff(x) * 1.05)
    slow = quadfront.mesh(dom, size=spec, gradation=1.2)
    fast = quadfront.mesh(dom, size=spec, gradation=2.0)
    assert slow.validate() == [] and fast.validate() == []
    assert len(slow.quads) > 1.3 * len(fast.quads)


@pytest.mark.skipif(__import__("shutil").which("ccx") is None, reason="needs CalculiX (ccx)")
def test_plate_with_a_hole_in_calculix():
    """experiments/plate_hole_ccx.py: the SCF within 2 % of 3.03 with the option the README
    shows, and 10-30 % low with the defaults."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "experiments" / "plate_hole_ccx.py"
    spec = importlib.util.spec_from_file_location("plate_hole_ccx", path)
    ccx = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ccx)
    label, nodes, _, hole, _, _, scf = ccx.quadfront_row("turn", size=0.25, elements_per_turn=200)
    assert abs(scf / ccx.REFERENCE - 1) <= 0.02 and hole >= 200 and nodes < 19_014
    scf_default = ccx.quadfront_row("defaults", size=0.25)[-1]
    assert 0.7 < scf_default / ccx.REFERENCE < 0.9
