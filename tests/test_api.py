"""The public Python API: ``quadfront.mesh`` on every kind of input, outputs, and errors."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon

import quadfront
from quadfront import DomainError, MeshingError, OptionError, QuadfrontError, SizeError

SQUARE = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
HOLE = [(0.3, 0.3), (0.3, 0.7), (0.7, 0.7), (0.7, 0.3)]


def assert_good_mesh(m: quadfront.Mesh, domain=None) -> None:
    assert m.points.dtype == np.float64 and m.points.ndim == 2 and m.points.shape[1] == 2
    assert m.quads.dtype == np.int64 and m.quads.shape[1] == 4 and len(m.quads) > 0
    assert m.region.shape == (len(m.quads),)
    assert m.validate() == []
    if domain is not None:  # polygonal domains: the mesh covers them exactly
        assert quadfront.check(m.points, m.quads, domain) == []


def test_public_names() -> None:
    for name in quadfront.__all__:
        assert getattr(quadfront, name) is not None, name
    assert callable(quadfront.mesh)
    assert isinstance(quadfront.__version__, str) and quadfront.__version__
    for err in (DomainError, SizeError, MeshingError, OptionError, quadfront.WeightsError):
        assert issubclass(err, QuadfrontError)
    assert "rules" in quadfront.POLICIES


def test_import_is_light() -> None:
    code = ("import sys, quadfront; "
            "print([m for m in ('matplotlib', 'meshio', 'torch') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_mesh_a_geojson_dict() -> None:
    dom = {"type": "Polygon", "coordinates": [[*SQUARE, SQUARE[0]], [*HOLE, HOLE[0]]]}
    m = quadfront.mesh(dom, size=0.1)
    assert_good_mesh(m, dom)
    assert m.info["policy"] == "rules"  # the default
    assert set(m.info) >= {"policy", "size", "time_s", "fallbacks", "type_counts"}


def test_mesh_a_shapely_polygon() -> None:
    poly = Polygon(SQUARE, holes=[HOLE])
    m = quadfront.mesh(poly, size=0.1)
    assert_good_mesh(m, poly)
    assert sum(q.area for q in map(Polygon, m.points[m.quads])) == pytest.approx(poly.area)


def test_mesh_coordinates() -> None:
    m = quadfront.mesh([SQUARE, HOLE], size=0.1)
    assert_good_mesh(m, quadfront.load([SQUARE, HOLE]))
    rect = quadfront.mesh([(0, 0), (2, 0), (2, 1), (0, 1)], size=0.25)
    assert len(rect.quads) == 32


def test_mesh_a_path_and_a_domain(tmp_path: Path) -> None:
    path = tmp_path / "square.geojson"
    path.write_text(json.dumps({"type": "Polygon", "coordinates": [[*SQUARE, SQUARE[0]]]}))
    a = quadfront.mesh(path, size=0.2)
    b = quadfront.mesh(quadfront.load(str(path)), size=0.2)
    assert_good_mesh(a)
    np.testing.assert_array_equal(a.quads, b.quads)


def test_same_input_same_mesh() -> None:
    a = quadfront.mesh(quadfront.examples.path("gear"))
    b = quadfront.mesh(quadfront.examples.path("gear"))
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.quads, b.quads)


def test_default_size_is_a_twentieth_of_the_bounding_box() -> None:
    m = quadfront.mesh([(0, 0), (4, 0), (4, 2), (0, 2)])
    assert m.info["size"] == pytest.approx(0.2)


def test_quality_and_report() -> None:
    m = quadfront.mesh([SQUARE, HOLE], size=0.1)
    q = m.quality()
    assert q == {**quadfront.quality_report(m.points, m.quads), "time_s": m.info["time_s"]}
    assert q["quads"] == len(m.quads) and q["vertices"] == len(m.points)
    assert 0 < q["sj_worst"] <= q["sj_mean"] <= q["sj_best"] <= 1
    rep = m.report()
    assert rep["policy"] == "rules" and rep["sj_worst"] == q["sj_worst"]
    json.dumps(rep)  # plain values


@pytest.mark.parametrize("ext", [".vtu", ".inp", ".msh"])
def test_write_and_read_back(tmp_path: Path, ext: str) -> None:
    from quadfront import io

    m = quadfront.mesh(quadfront.examples.path("two_regions"), size=0.2)
    path = m.write(tmp_path / f"m{ext}")
    points, quads, region = io.read(path)
    np.testing.assert_allclose(points, m.points)
    np.testing.assert_array_equal(quads, m.quads)
    np.testing.assert_array_equal(region, m.region)
    assert set(m.region.tolist()) == {0, 1}


def test_to_meshio() -> None:
    m = quadfront.mesh(SQUARE, size=0.25)
    mm = m.to_meshio()
    assert mm.cells[0].type == "quad" and len(mm.cells[0].data) == len(m.quads)
    np.testing.assert_array_equal(mm.cell_data["region"][0], m.region)


def test_plot_and_save_png(tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    m = quadfront.mesh([SQUARE, HOLE], size=0.1)
    ax = Figure().add_subplot()
    assert m.plot(ax=ax) is ax
    png = m.save_png(tmp_path / "m.png", color="quality")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("size", [-1.0, 0.0, float("nan"), float("inf"), "abc"])
def test_bad_sizes(size) -> None:
    with pytest.raises(SizeError, match="size must be a (positive|number)"):
        quadfront.mesh(SQUARE, size=size)


def test_too_small_sizes() -> None:
    with pytest.raises(SizeError, match="absurdly small"):
        quadfront.mesh(SQUARE, size=1e-12)
    with pytest.raises(SizeError, match=r"would give about .* quads"):
        quadfront.mesh(SQUARE, size=1e-5)
    with pytest.raises(SizeError, match="limit 10"):
        quadfront.mesh(SQUARE, size=0.1, max_elements=10)


def test_bad_options() -> None:
    with pytest.raises(OptionError, match="unknown policy 'nosuch'"):
        quadfront.mesh(SQUARE, policy="nosuch")
    m = quadfront.mesh(SQUARE, size=0.25)
    with pytest.raises(OptionError, match="unknown output extension '.foo'"):
        m.write("out.foo")


def test_bad_domains(tmp_path: Path) -> None:
    with pytest.raises(DomainError, match=r"ring 0 \(exterior\) of region 0 crosses itself"):
        quadfront.mesh([(0, 0), (1, 1), (1, 0), (0, 1)])
    with pytest.raises(DomainError, match="file not found"):
        quadfront.mesh(tmp_path / "nosuch.geojson")
    with pytest.raises(DomainError, match="unknown example"):
        quadfront.examples.path("nosuch")
    with pytest.raises(QuadfrontError):
        quadfront.mesh(42)


@pytest.mark.remeshed_by_rules
def test_a_refused_learned_mesh_is_remeshed_by_rules_and_counted() -> None:
    """At the float limit (1e-6 across, offset 1e7) rl's mesh rounds to coincident vertices:
    the guard refuses it, rules meshes the domain, and the report says so."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_seeding import _femur_like

    ring = _femur_like() * 1e-6 + 1e7
    m = quadfront.mesh(ring, 0.03e-6, policy="rl")
    assert m.validate() == []
    assert m.info["policy"] == "rl"
    assert m.info["fallbacks"].get("whole_mesh_by_rules") == 1
    assert m.info["refused_mesh"]
    raw = quadfront.mesh(ring, 0.03e-6, policy="rl", validate=False)
    assert raw.validate() != []      # the learned mesh itself really was invalid


@pytest.mark.parametrize("wkt, size", [
    ("POLYGON ((0 0, 3 0, 2.2 0.8, 0 0))", 0.05),             # an acute triangle
    ("POLYGON ((0.533 -0.217, 0.645 -0.541, 0.331 -0.65, 0.198 -0.483, 0.171 -0.63, "
     "-0.506 -0.483, -0.479 -0.436, 0.733 0.578, 0.533 -0.217))", 0.03),  # a long wedge
])
def test_a_wedge_is_not_filled_with_a_sheared_grid(wkt: str, size: float) -> None:
    # the rules once copied a sheared corner row after row (mean SJ 0.71 and 0.70 here)
    from shapely import wkt as shapely_wkt

    m = quadfront.mesh(shapely_wkt.loads(wkt), size=size)
    assert m.validate() == []
    assert m.report()["sj_mean"] > 0.9
