"""Boundary fidelity: the mesh follows the input boundary within the boundary tolerance
(``quadfront.fidelity``), judged against the input domain, not against the seeds."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import shapely

import quadfront
from quadfront import validate
from quadfront.errors import OptionError
from quadfront.fidelity import Tolerance, pin_steps
from quadfront.seeding import MIN_SIZE_DIVISOR
from quadfront.validate import boundary_distance


def gentle_polygon(n: int = 24, seed: int = 3, scale: float = 300.0) -> np.ndarray:
    """A coarse star-shaped polygon whose vertices turn by 8-25 degrees: real corners of the
    outline that the 30-degree corner rule alone skipped (0.13 h off at size 31)."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 2 * math.pi, n))
    r = 1 + 0.12 * rng.standard_normal(n).clip(-2, 2)
    return scale * np.c_[r * np.cos(t), r * np.sin(t)]


def independent_distance(m: quadfront.Mesh, domain_poly: shapely.Geometry) -> float:
    """Hausdorff distance between the mesh's boundary and the domain's, by shapely alone."""
    cells = shapely.polygons(m.points[m.quads])
    mesh_boundary = shapely.union_all(cells).boundary
    return shapely.hausdorff_distance(mesh_boundary, domain_poly.boundary, densify=0.01)


@pytest.mark.parametrize("policy", quadfront.POLICIES)
def test_a_coarse_polygon_with_gentle_corners_is_followed(policy: str) -> None:
    ring = gentle_polygon()
    poly = shapely.Polygon(ring)
    size = 31.0
    m = quadfront.mesh(poly, size, policy=policy)
    d = independent_distance(m, poly)
    assert d <= 0.05 * size
    assert boundary_distance(m.points, m.quads, poly) == pytest.approx(d, rel=0.05, abs=1e-9)
    assert validate.check(m.points, m.quads, poly, min_size=size / MIN_SIZE_DIVISOR) == []
    area = float(quadfront.geometry.cell_areas(m.points, m.quads).sum())
    assert abs(area - poly.area) <= 5e-3 * poly.area
    # nothing sticks out of the domain beyond the tolerance
    outside = shapely.union_all(shapely.polygons(m.points[m.quads])).difference(poly)
    far = shapely.distance(shapely.points(shapely.get_coordinates(outside)), poly)
    assert far.max(initial=0.0) <= 0.05 * size


def test_keep_vertices_makes_every_input_vertex_a_mesh_vertex() -> None:
    ring = gentle_polygon(n=60, seed=9)
    m = quadfront.mesh(shapely.Polygon(ring), 31.0, keep_vertices=True)
    mesh_vertices = {tuple(p) for p in m.points.tolist()}
    assert all(tuple(v) in mesh_vertices for v in ring.tolist())
    assert boundary_distance(m.points, m.quads, shapely.Polygon(ring)) < 1e-9 * 300
    default = quadfront.mesh(shapely.Polygon(ring), 31.0)
    assert not all(tuple(v) in {tuple(p) for p in default.points.tolist()} for v in ring.tolist())


@pytest.mark.parametrize(("scale", "offset"), [(1e-6, 0.0), (1e7, 0.0), (1.0, 1e6)])
def test_fidelity_holds_at_every_scale(scale: float, offset: float) -> None:
    ring = gentle_polygon(scale=1.0) * scale + offset
    poly = shapely.Polygon(ring)
    size = 0.1 * scale
    m = quadfront.mesh(poly, size)
    assert boundary_distance(m.points, m.quads, poly) <= 0.05 * size
    assert m.validate() == []


def noisy_ellipse(n: int = 1500, seed: int = 99) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    r = 1 + 0.05 * np.sin(7 * t) + 0.002 * rng.standard_normal(n)
    return np.c_[3 * r * np.cos(t), r * np.sin(t)]


def test_a_noisy_trace_meshes_coarsely_with_a_tolerance_of_the_users_own() -> None:
    ring = noisy_ellipse()
    poly = shapely.Polygon(ring)
    m = quadfront.mesh(poly, 0.3, boundary_tolerance=0.02)
    assert boundary_distance(m.points, m.quads, poly) <= 0.02
    assert m.validate() == []
    assert validate.check(m.points, m.quads, poly, boundary_tolerance=0.02) == []
    # the noise is not meshed (its 0.006 zigzags at the size floor 0.0375 would make tens
    # of thousands of quads): a few times area / size^2
    assert len(m.quads) < 5 * poly.area / 0.3**2
    # every mesh boundary vertex is on the input trace
    tree = shapely.STRtree([poly.exterior])
    bv = np.unique(quadfront.topology.boundary_edges(m.quads))
    _, dist = tree.query_nearest(shapely.points(m.points[bv]), return_distance=True)
    assert dist.max() < 1e-12 * 3


def test_boundary_layers_put_their_boundary_vertices_on_the_input_boundary() -> None:
    from quadfront.bench import suites

    case = suites.heldout(names=["glyph_amp"])[0]
    m = quadfront.mesh(case.domain, case.size, boundary_layers=3, bl_on="all")
    assert m.validate() == []
    assert validate.check(m.points, m.quads, case.domain,
                          min_size=case.size / MIN_SIZE_DIVISOR) == []
    assert boundary_distance(m.points, m.quads, case.domain) <= 0.05 * case.size


def test_tolerance_parsing() -> None:
    assert Tolerance.parse(None) == Tolerance(0.05, True)
    assert Tolerance.parse("0.1h") == Tolerance(0.1, True)
    assert Tolerance.parse(" 2e-3 ") == Tolerance(0.002, False)
    assert Tolerance.parse(0.5) == Tolerance(0.5, False)
    assert str(Tolerance.parse("0.05h")) == "0.05h"
    for bad in ("-1", "0", "abc", "0.1m", float("nan"), "inf"):
        with pytest.raises(OptionError):
            Tolerance.parse(bad)
    np.testing.assert_allclose(Tolerance.parse("0.1h").at(np.array([1.0, 2.0])), [0.1, 0.2])


def test_pins_land_on_seed_indices_in_order() -> None:
    pins = np.array([0.2, 0.3, 5.5, 9.9])
    steps, idx = pin_steps(0.0, 10.0, pins)
    n = len(steps) + 1
    assert n % 2 == 0 and list(idx) == sorted(set(idx.tolist())) and 1 <= idx[0] < idx[-1] < n
    h = np.diff(np.r_[0.0, steps, 10.0])
    assert np.all(h > 0)
    np.testing.assert_array_equal(steps[idx - 1], pins)
    # between pins, the spacing the size function asks (one unit), rounded per gap
    assert np.all(np.abs(h[idx[1]:idx[3]] - 1.0) <= 0.1 + 1e-12)


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadfront", *args], capture_output=True,
                          text=True, timeout=600)


def test_cli_tolerance_keep_vertices_and_quality_report(tmp_path) -> None:
    src = tmp_path / "poly.geojson"
    coords = gentle_polygon().tolist()
    src.write_text(json.dumps({"type": "Polygon", "coordinates": [coords + coords[:1]]}))
    out = tmp_path / "m.vtu"
    r = run_cli("mesh", str(src), "--size", "31", "--keep-vertices", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "boundary within" in r.stdout
    r = run_cli("quality", str(out), "--domain", str(src), "--size", "31")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Hausdorff distance" in r.stdout and "VALID" in r.stdout
    r = run_cli("quality", str(out), "--domain", str(src), "--json")
    assert json.loads(r.stdout)["boundary_distance"] < 1e-9
    r = run_cli("mesh", str(src), "--size", "31", "--boundary-tolerance", "lots")
    assert r.returncode == 2 and r.stderr.startswith("error: boundary tolerance")
    assert "Traceback" not in r.stderr
