"""DXF and SVG drawings as domains: built here (ezdxf writes DXF, SVG is text), loaded, compared
with the geometry drawn (areas within the flattening bound, vertices on the curves), meshed and
validated; what is not read is named in one warning; the CLI reads them by extension."""
from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import quadfront
from quadfront import drawings, examples, validate
from quadfront.cli import main
from quadfront.drawings import DrawingWarning
from quadfront.errors import DomainError
from quadfront.seeding import MIN_SIZE_DIVISOR

ezdxf = pytest.importorskip("ezdxf")
pytest.importorskip("svgelements")


def flat_tol(dom: quadfront.Domain) -> float:
    """The default flattening tolerance of a drawing with the domain's bounding box."""
    x0, y0, x1, y1 = dom.bounds
    return drawings.FLATTEN_RTOL * math.hypot(x1 - x0, y1 - y0)


def load_quiet(path: Path) -> quadfront.Domain:
    """Load a drawing that must not warn (everything in it is read)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", DrawingWarning)
        return quadfront.load(path)


def mesh_valid(src, size: float) -> quadfront.Mesh:
    """Mesh ``src`` and check it against its seeds and against the loaded drawing."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DrawingWarning)
        dom = quadfront.load(src)
        m = quadfront.mesh(src, size)
    assert len(m.quads) > 0
    assert m.validate() == []
    # the boundary within the default tolerance of the drawing (0.05 times the local element
    # size, never counted below the seeder's size floor)
    assert validate.check(m.points, m.quads, dom, min_size=size / MIN_SIZE_DIVISOR) == []
    assert validate.boundary_distance(m.points, m.quads, dom) <= 0.05 * size
    assert set(m.region.tolist()) == set(range(len(dom.regions)))
    return m


def ring_vertices_on_circle(ring: np.ndarray, c, r: float, tol: float) -> None:
    """Every vertex on the circle (to round-off), every chord within ``tol`` of it."""
    d = np.hypot(*(ring - np.asarray(c)).T)
    assert np.abs(d - r).max() <= 1e-9 * r
    mid = 0.5 * (ring + np.roll(ring, -1, axis=0))
    sag = r - np.hypot(*(mid - np.asarray(c)).T)
    assert sag.max() <= tol and sag.min() >= 0


# --- DXF ---------------------------------------------------------------------------------------


def plate_dxf(path: Path, scale: float = 1.0, text: bool = True) -> Path:
    """A 100 x 60 plate with fillets of radius 10 (LINE + ARC, mixed directions), two CIRCLE
    holes of radius 8; millimeters."""
    doc = ezdxf.new(units=4)
    msp = doc.modelspace()
    s = scale
    w, h, r = 100 * s, 60 * s, 10 * s
    msp.add_line((r, 0), (w - r, 0))
    msp.add_arc((w - r, r), r, 270, 360)
    msp.add_line((w, h - r), (w, r))
    msp.add_arc((w - r, h - r), r, 0, 90)
    msp.add_line((r, h), (w - r, h))
    msp.add_arc((r, h - r), r, 90, 180)
    msp.add_line((0, h - r), (0, r))
    msp.add_arc((r, r), r, 180, 270)
    msp.add_circle((25 * s, 30 * s), 8 * s)
    msp.add_circle((75 * s, 30 * s), 8 * s)
    if text:
        msp.add_text("PLATE", dxfattribs={"insert": (40 * s, 50 * s)})
        msp.add_text("NOTE", dxfattribs={"insert": (40 * s, 10 * s)})
    doc.saveas(path)
    return path


PLATE_AREA = 100 * 60 - (4 - math.pi) * 100 - 2 * math.pi * 64
PLATE_CURVES = 2 * math.pi * 10 + 2 * 2 * math.pi * 8   # the length of the curved boundary


def test_dxf_plate_lines_arcs_circles(tmp_path: Path) -> None:
    with pytest.warns(DrawingWarning, match=r"not read: 2 TEXT"):
        dom = quadfront.load(plate_dxf(tmp_path / "plate.dxf"))
    assert dom.units == "millimeters"
    assert len(dom.regions) == 1 and len(dom.regions[0].holes) == 2
    tol = flat_tol(dom)
    # chords lie inside the arcs: the error is at most tol per unit of curve length
    assert abs(dom.area - PLATE_AREA) <= tol * PLATE_CURVES
    assert abs(dom.area - PLATE_AREA) > 0  # (the curves are flattened, not dropped)
    holes = sorted(dom.regions[0].holes, key=lambda a: a[:, 0].mean())
    for hole, cx in zip(holes, (25.0, 75.0)):
        ring_vertices_on_circle(hole, (cx, 30.0), 8.0, tol)
    assert dom.bounds == (0.0, 0.0, 100.0, 60.0)
    mesh_valid(tmp_path / "plate.dxf", 4.0)


@pytest.mark.parametrize("scale", [1e-6, 1e7])
def test_dxf_tolerances_scale_with_the_drawing(tmp_path: Path, scale: float) -> None:
    dom = load_quiet(plate_dxf(tmp_path / "plate.dxf", scale, text=False))
    assert len(dom.regions) == 1 and len(dom.regions[0].holes) == 2
    assert abs(dom.area / scale**2 - PLATE_AREA) <= flat_tol(dom) / scale * PLATE_CURVES


def slot_dxf(path: Path, mirrored: bool = False) -> Path:
    """A slot (stadium) 40 long, 10 wide: a closed LWPOLYLINE whose two bulges are half circles."""
    doc = ezdxf.new(units=0)
    attribs = {"extrusion": (0, 0, -1)} if mirrored else {}
    doc.modelspace().add_lwpolyline([(0, 0, 0), (40, 0, 1), (40, 10, 0), (0, 10, 1)],
                                    format="xyb", close=True, dxfattribs=attribs)
    doc.saveas(path)
    return path


@pytest.mark.parametrize("mirrored", [False, True])
def test_dxf_lwpolyline_bulges_are_arcs(tmp_path: Path, mirrored: bool) -> None:
    dom = load_quiet(slot_dxf(tmp_path / "slot.dxf", mirrored))
    assert dom.units == "unitless"
    exact = 40 * 10 + math.pi * 25
    assert abs(dom.area - exact) <= flat_tol(dom) * 2 * math.pi * 5
    x0, y0, x1, y1 = dom.bounds
    assert (x0, x1) == ((-45.0, 5.0) if mirrored else (-5.0, 45.0))
    assert (y0, y1) == (0.0, 10.0)
    ext = dom.regions[0].exterior
    cx = -40.0 if mirrored else 40.0
    right = ext[ext[:, 0] * np.sign(cx) > 40.0]
    ring_vertices_on_circle(right, (cx, 5.0), 5.0, np.inf)
    mesh_valid(tmp_path / "slot.dxf", 2.0)


def test_dxf_spline_ellipse_and_nesting(tmp_path: Path) -> None:
    """A SPLINE edge, an ELLIPSE hole, and squares nested three deep (the island is a region)."""
    doc = ezdxf.new()
    msp = doc.modelspace()
    # the outline: a line below, a quadratic B-spline above (a parabola: 4/3 above its chord)
    msp.add_line((0, 0), (20, 0))
    msp.add_line((20, 0), (20, 10))
    msp.add_open_spline([(20, 10), (10, 30), (0, 10)], degree=2)
    msp.add_line((0, 10), (0, 0))
    msp.add_ellipse((5, 8), major_axis=(3, 0), ratio=0.5)
    for half in (4, 2, 1):  # nested squares: a hole, an island in it, a hole in the island
        pts = [(14 - half, 8 - half), (14 + half, 8 - half), (14 + half, 8 + half),
               (14 - half, 8 + half)]
        msp.add_lwpolyline(pts, close=True)
    doc.saveas(tmp_path / "s.dxf")
    dom = load_quiet(tmp_path / "s.dxf")
    assert len(dom.regions) == 2
    island, big = sorted(dom.regions, key=lambda r: r.area)
    assert len(island.holes) == 1 and island.area == pytest.approx(16.0 - 4.0, rel=1e-12)
    assert len(big.holes) == 2  # the ellipse and the square of side 8
    # the parabola adds 2/3 of its control triangle (base 20, height 20)
    exact = 200 + 2 / 3 * 200 - math.pi * 3 * 1.5 - 64
    assert abs(big.area - exact) <= flat_tol(dom) * (45 + 15)
    assert big.exterior[:, 1].max() == pytest.approx(20.0, abs=flat_tol(dom))  # the apex
    mesh_valid(tmp_path / "s.dxf", 1.0)


def test_dxf_blocks_and_closed_splines(tmp_path: Path) -> None:
    """Block references are exploded (a circle under a non-uniform scale is an ellipse); a
    closed (unclamped) spline is read over its defined parameter range."""
    from ezdxf.math import closed_uniform_bspline

    doc = ezdxf.new()
    msp = doc.modelspace()
    doc.blocks.new("HOLE").add_circle((0, 0), 1)
    msp.add_lwpolyline([(0, 0), (30, 0), (30, 10), (0, 10)], close=True)
    msp.add_blockref("HOLE", (5, 5))
    msp.add_blockref("HOLE", (15, 5), dxfattribs={"xscale": 2, "yscale": 1})
    frame = [(21, 3), (27, 3), (27, 7), (21, 7)]
    msp.add_spline().apply_construction_tool(closed_uniform_bspline(frame))
    doc.saveas(tmp_path / "b.dxf")
    dom = load_quiet(tmp_path / "b.dxf")
    assert len(dom.regions) == 1 and len(dom.regions[0].holes) == 3
    spline_hole = max(dom.regions[0].holes, key=lambda h: h[:, 0].mean())
    x0, y0, x1, y1 = (*spline_hole.min(axis=0), *spline_hole.max(axis=0))
    assert 21 < x0 < x1 < 27 and 3 < y0 < y1 < 7  # inside its control frame
    ellipse = sorted(dom.regions[0].holes, key=lambda h: h[:, 0].mean())[1]
    assert np.abs(((ellipse[:, 0] - 15) / 2) ** 2 + (ellipse[:, 1] - 5) ** 2 - 1).max() < 1e-9
    mesh_valid(tmp_path / "b.dxf", 0.8)


def shared_dxf(path: Path) -> Path:
    """[0, 4] x [0, 3] split at y = 1.5 by an ARC and a SPLINE drawn on both layers (the upper
    layer draws the spline the other way round, with one more knot: other control points)."""
    from ezdxf.math import BSpline

    doc = ezdxf.new()
    msp = doc.modelspace()
    low, high = {"layer": "LOW"}, {"layer": "HIGH"}
    spline = BSpline([(2, 1.5), (2.7, 2.5), (3.3, 0.5), (4, 1.5)], order=4)
    for attribs, curve in ((low, spline), (high, spline.insert_knot(0.3).reverse())):
        msp.add_arc((1, 1.5), 1, 180, 360, dxfattribs=attribs)
        msp.add_spline(dxfattribs=attribs).apply_construction_tool(curve)
    for a, b in (((0, 0), (4, 0)), ((4, 0), (4, 1.5)), ((0, 1.5), (0, 0))):
        msp.add_line(a, b, dxfattribs=low)
    for a, b in (((0, 1.5), (0, 3)), ((0, 3), (4, 3)), ((4, 3), (4, 1.5))):
        msp.add_line(a, b, dxfattribs=high)
    doc.saveas(path)
    return path


def test_dxf_layers_sharing_curves_are_conformal(tmp_path: Path) -> None:
    dom = load_quiet(shared_dxf(tmp_path / "shared.dxf"))
    assert len(dom.regions) == 2
    a, b = (set(map(tuple, r.exterior.tolist())) for r in dom.regions)
    shared = a & b
    # the arc and the spline carry the same (bitwise) vertices on both sides
    assert len(shared) > 20
    assert all(0.5 - 1e-12 <= y <= 2.5 for _, y in shared)
    # so the two regions tile the rectangle exactly, whatever the flattening
    assert dom.area == pytest.approx(12.0, rel=1e-12)
    m = mesh_valid(tmp_path / "shared.dxf", 0.25)
    assert set(m.region.tolist()) == {0, 1}


def test_dxf_layers_nest_holes_and_islands(tmp_path: Path) -> None:
    """The outline on one layer, its holes on another, an island in a hole on a third: the
    layers nest like loops (an overlap is a hole), and the island is a region."""
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (40, 0), (40, 20), (0, 20)], close=True,
                       dxfattribs={"layer": "OUTLINE"})
    for x in (10, 30):
        msp.add_circle((x, 10), 6, dxfattribs={"layer": "HOLES"})
    msp.add_circle((30, 10), 3, dxfattribs={"layer": "ISLAND"})
    # the outline drawn again on another layer counts once
    msp.add_lwpolyline([(0, 0), (40, 0), (40, 20), (0, 20)], close=True,
                       dxfattribs={"layer": "BORDER"})
    doc.saveas(tmp_path / "n.dxf")
    dom = load_quiet(tmp_path / "n.dxf")
    assert sorted(len(r.holes) for r in dom.regions) == [0, 2]
    island = min(dom.regions, key=lambda r: r.area)
    tol = flat_tol(dom)
    assert abs(island.area - 9 * math.pi) <= tol * 6 * math.pi
    assert abs(dom.area - (800 - 72 * math.pi + 9 * math.pi)) <= tol * 30 * math.pi
    mesh_valid(tmp_path / "n.dxf", 1.5)


def test_dxf_curves_split_differently_on_two_layers(tmp_path: Path) -> None:
    """A half circle drawn whole on one layer and in two arcs (split at 70 degrees) on the
    other; a third layer's corner meets the middle of a side: every side gets the split
    points, so the regions tile the area."""
    doc = ezdxf.new()
    msp = doc.modelspace()
    low, high = {"layer": "LOW"}, {"layer": "HIGH"}
    # LOW: y <= 10 below the arc bulging up from (0, 10) to (20, 10), centre (10, 10)
    msp.add_lwpolyline([(20, 10), (20, 0), (0, 0), (0, 10)], dxfattribs=low)
    msp.add_arc((10, 10), 10, 0, 180, dxfattribs=low)
    # HIGH: above it up to y = 30, its arc in two pieces; RIGHT's corner (20, 20) on its side
    msp.add_arc((10, 10), 10, 0, 70, dxfattribs=high)
    msp.add_arc((10, 10), 10, 70, 180, dxfattribs=high)
    msp.add_lwpolyline([(0, 10), (0, 30), (20, 30), (20, 10)], dxfattribs=high)
    # (its corner 3e-8 off the side: within the join tolerance, beyond the snapping of load)
    msp.add_lwpolyline([(20, 0), (35, 0), (35, 20), (20 - 3e-8, 20)], close=True,
                       dxfattribs={"layer": "RIGHT"})
    doc.saveas(tmp_path / "split.dxf")
    dom = load_quiet(tmp_path / "split.dxf")
    assert len(dom.regions) == 3
    assert dom.area == pytest.approx(20 * 30 + 15 * 20, rel=1e-9)
    split = (10 + 10 * math.cos(math.radians(70)), 10 + 10 * math.sin(math.radians(70)))
    for r in dom.regions[:2]:
        assert np.hypot(*(r.exterior - split).T).min() < 1e-9
    mesh_valid(tmp_path / "split.dxf", 1.5)


def test_dxf_bracket_example_has_a_conformal_bushing() -> None:
    path = examples.path("bracket.dxf")
    assert path.is_file() and "bracket.dxf" in examples.drawings()
    with pytest.warns(DrawingWarning, match="1 TEXT"):
        dom = quadfront.load(path)
    assert dom.units == "millimeters"
    bushing = min(dom.regions, key=lambda r: r.area)
    plate = max(dom.regions, key=lambda r: r.area)
    assert len(plate.holes) == 4 and len(bushing.holes) == 1
    tol = flat_tol(dom)
    assert abs(bushing.area - math.pi * (144 - 49)) <= tol * 2 * math.pi * 19
    bore = max(plate.holes, key=lambda h: abs(np.ptp(h[:, 0])))
    assert set(map(tuple, bore.tolist())) == set(map(tuple, bushing.exterior.tolist()))
    mesh_valid(path, 5.0)


def test_flattening_tolerance_can_be_given(tmp_path: Path) -> None:
    path = plate_dxf(tmp_path / "plate.dxf", text=False)
    fine, coarse = (drawings.read(path, tolerance=t) for t in (1e-3, 0.1))
    assert coarse.units == "millimeters"
    a, b = quadfront.load(fine), quadfront.load(coarse)
    assert b.n_vertices < a.n_vertices
    for dom, tol in ((a, 1e-3), (b, 0.1)):
        assert abs(dom.area - PLATE_AREA) <= tol * PLATE_CURVES
        ring_vertices_on_circle(dom.regions[0].holes[0], dom.regions[0].holes[0].mean(axis=0)
                                .round(6), 8.0, tol)
    mesh_valid(coarse, 5.0)
    with pytest.raises(DomainError, match="tolerance"):
        drawings.read(path, tolerance=0.0)


def test_dxf_open_chains_and_unread_entities_are_named(tmp_path: Path) -> None:
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (10, 0), (10, 10), (0, 10)], close=True)
    msp.add_line((20, 0), (30, 0))
    msp.add_line((30, 0), (30, 5))
    msp.add_text("T")
    msp.add_point((1, 1))
    doc.saveas(tmp_path / "o.dxf")
    with pytest.warns(DrawingWarning) as record:
        dom = quadfront.load(tmp_path / "o.dxf")
    messages = [str(w.message) for w in record]
    assert len(messages) == 1 and "\n" not in messages[0]
    assert "1 POINT" in messages[0] and "1 TEXT" in messages[0]
    assert "2 open curve ends" in messages[0]
    assert dom.area == pytest.approx(100.0)


def test_dxf_errors_are_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.dxf"
    bad.write_text("0\nSECTION\n2\nNONSENSE\n")
    with pytest.raises(DomainError):
        quadfront.load(bad)
    empty = tmp_path / "empty.dxf"
    ezdxf.new().saveas(empty)
    with pytest.raises(DomainError, match="no curve"):
        quadfront.load(empty)


@pytest.mark.parametrize("module, ext", [("ezdxf", "dxf"), ("svgelements", "svg")])
def test_missing_extra_is_one_line(tmp_path: Path, monkeypatch, capsys, module, ext) -> None:
    path = tmp_path / f"x.{ext}"
    path.write_text("0\nEOF\n" if ext == "dxf" else "<svg/>")
    monkeypatch.setitem(sys.modules, module, None)  # import fails
    with pytest.raises(DomainError, match=rf"needs {module}: pip install 'quadfront\[cad\]'"):
        quadfront.load(path)
    assert main(["mesh", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "quadfront[cad]" in err


# --- SVG ---------------------------------------------------------------------------------------


def svg(body: str, height: float = 200) -> str:
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="300" height="{height}" '
            f'viewBox="0 0 300 {height}">{body}</svg>')


def write(tmp_path: Path, text: str, name: str = "d.svg") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def cubic_area(p: np.ndarray) -> float:
    """The signed area term of Green's theorem along a cubic Bezier (dense sampling)."""
    t = np.linspace(0.0, 1.0, 200_001)[:, None]
    pts = ((1 - t) ** 3 * p[0] + 3 * (1 - t) ** 2 * t * p[1] + 3 * (1 - t) * t ** 2 * p[2]
           + t ** 3 * p[3])
    return 0.5 * float(np.sum(pts[:-1, 0] * pts[1:, 1] - pts[1:, 0] * pts[:-1, 1]))


def test_svg_transform_beziers_and_arcs(tmp_path: Path) -> None:
    body = ('<g transform="translate(100 50) rotate(30) scale(2)">'
            '<path d="M 0 0 L 60 0 A 20 20 0 0 1 60 40 L 0 40 C -15 30 -15 10 0 0 Z"/></g>')
    dom = load_quiet(write(tmp_path, svg(body)))
    assert dom.units == "px"
    assert len(dom.regions) == 1 and not dom.regions[0].holes
    ctrl = np.array([(0, 40), (-15, 30), (-15, 10), (0, 0)], dtype=float)
    # the cubic's ends lie on x = 0, so the chord adds nothing to Green's sum
    exact = 4 * (60 * 40 + math.pi * 400 / 2 + abs(cubic_area(ctrl)))
    tol = flat_tol(dom)
    assert abs(dom.area - exact) <= tol * (2 * math.pi * 20 + 2 * 60)
    # the path's first point: transformed to (100, 50), then the y axis flipped (200 - y)
    ext = dom.regions[0].exterior
    assert np.hypot(*(ext - (100.0, 150.0)).T).min() <= 1e-9
    # the arc's vertices lie on its circle (centre (60, 20) under the transform)
    c = np.array([100 + 2 * (60 * math.cos(math.pi / 6) - 20 * math.sin(math.pi / 6)),
                  50 + 2 * (60 * math.sin(math.pi / 6) + 20 * math.cos(math.pi / 6))])
    c[1] = 200 - c[1]
    d = np.hypot(*(ext - c).T)
    on_arc = ext[np.abs(d - 40) < 1e-6]
    assert len(on_arc) > 10
    mesh_valid(tmp_path / "d.svg", 12.0)


def test_svg_arc_under_a_skew_stays_on_its_ellipse(tmp_path: Path) -> None:
    """A half circle under matrix(2 0.5 0 1 0 0): every vertex maps back onto the circle."""
    body = '<path transform="matrix(2 0.5 0 1 0 0)" d="M10 10 h20 a10 10 0 0 1 0 20 h-20 z"/>'
    dom = load_quiet(write(tmp_path, svg(body, height=100)))
    exact = 2 * (400 + math.pi * 50)  # the transform doubles areas
    tol = flat_tol(dom)
    assert abs(dom.area - exact) <= tol * 2 * 2 * math.pi * 10
    ext = dom.regions[0].exterior
    local = np.column_stack([ext[:, 0] / 2, (100 - ext[:, 1]) - ext[:, 0] / 4])  # undo it
    d = np.hypot(local[:, 0] - 30, local[:, 1] - 20)
    on_arc = local[:, 0] > 30 + 1e-9
    assert on_arc.sum() > 10 and np.abs(d[on_arc] - 10).max() < 1e-9
    mesh_valid(tmp_path / "d.svg", 4.0)


def test_svg_outlines_nest_like_a_drawing(tmp_path: Path) -> None:
    """Shapes with fill="none" are outlines: a rectangle, a circle in it (a hole) and a circle
    in that (an island); width in mm, so coordinates are px (96 per inch)."""
    text = ('<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="50mm" '
            'viewBox="0 0 100 50"><rect width="100" height="50" style="fill:none;stroke:red"/>'
            '<circle cx="30" cy="25" r="10" fill="none" stroke="black"/>'
            '<circle cx="30" cy="25" r="4" fill="none"/></svg>')
    dom = load_quiet(write(tmp_path, text))
    px = 96 / 25.4
    assert dom.bounds[2] == pytest.approx(100 * px) and dom.bounds[3] == pytest.approx(50 * px)
    assert sorted(len(r.holes) for r in dom.regions) == [0, 1]
    exact = (5000 - 100 * math.pi + 16 * math.pi) * px**2
    assert abs(dom.area - exact) <= flat_tol(dom) * 2 * math.pi * 14 * px
    mesh_valid(tmp_path / "d.svg", 8.0)


CIRCLE = {1: "a 8 8 0 1 1 16 0 a 8 8 0 1 1 -16 0", 0: "a 8 8 0 1 0 16 0 a 8 8 0 1 0 -16 0"}


@pytest.mark.parametrize("rule, sweep, hole", [("evenodd", 1, True), ("evenodd", 0, True),
                                               ("nonzero", 0, True), ("nonzero", 1, False)])
def test_svg_fill_rule_decides_holes(tmp_path: Path, rule: str, sweep: int, hole: bool) -> None:
    """The rectangle runs the positive way; the circle one way (sweep 1) or the other (0)."""
    body = f'<path fill-rule="{rule}" d="M 0 0 H 40 V 30 H 0 Z M 12 15 {CIRCLE[sweep]} Z"/>'
    dom = load_quiet(write(tmp_path, svg(body, height=30)))
    assert len(dom.regions) == 1
    tol = flat_tol(dom)
    if hole:
        assert len(dom.regions[0].holes) == 1
        assert abs(dom.area - (1200 - 64 * math.pi)) <= tol * 16 * math.pi
        ring_vertices_on_circle(dom.regions[0].holes[0], (20, 15), 8, tol)
        mesh_valid(tmp_path / "d.svg", 1.5)
    else:
        assert not dom.regions[0].holes and dom.area == pytest.approx(1200.0)


def test_svg_rect_is_flipped_to_look_like_the_drawing(tmp_path: Path) -> None:
    dom = load_quiet(write(tmp_path, svg('<rect x="10" y="10" width="30" height="20"/>', 100)))
    assert dom.bounds == (10.0, 70.0, 40.0, 90.0)
    assert dom.area == pytest.approx(600.0)
    mesh_valid(tmp_path / "d.svg", 4.0)


def test_svg_shapes_on_top_are_conformal_regions_and_white_cuts(tmp_path: Path) -> None:
    body = ('<rect x="0" y="0" width="60" height="40"/>'
            '<circle cx="20" cy="20" r="10" fill="red"/>'
            '<ellipse cx="45" cy="20" rx="8" ry="5" fill="white"/>')
    dom = load_quiet(write(tmp_path, svg(body, height=40)))
    assert len(dom.regions) == 2
    rect, disc = sorted(dom.regions, key=lambda r: -r.area)
    assert len(rect.holes) == 2 and not disc.holes
    tol = flat_tol(dom)
    assert abs(disc.area - 100 * math.pi) <= tol * 20 * math.pi
    assert abs(dom.area - (2400 - 40 * math.pi)) <= tol * 30 * math.pi
    hole = min(rect.holes, key=lambda h: np.hypot(*(h.mean(axis=0) - (20, 20))))
    assert set(map(tuple, hole.tolist())) == set(map(tuple, disc.exterior.tolist()))
    mesh_valid(tmp_path / "d.svg", 4.0)


def test_svg_shapes_sharing_an_arc_and_a_bezier_are_conformal(tmp_path: Path) -> None:
    """Three paths under a rotation: the arc and the cubic between them are drawn once each
    way round; both sides get the same vertices, so the regions tile the 70 x 60 box."""
    body = ('<g transform="rotate(17 35 30)">'
            '<path d="M 0 0 L 40 0 C 50 10 30 20 40 30 A 20 20 0 0 0 0 30 Z"/>'
            '<path d="M 0 30 A 20 20 0 0 1 40 30 L 70 30 L 70 60 L 0 60 Z" fill="blue"/>'
            '<path d="M 40 30 C 30 20 50 10 40 0 L 70 0 L 70 30 Z" fill="green"/></g>')
    dom = load_quiet(write(tmp_path, svg(body, height=100)))
    assert len(dom.regions) == 3
    assert dom.area == pytest.approx(70 * 60, rel=1e-12)
    rings = [set(map(tuple, r.exterior.tolist())) for r in dom.regions]
    assert len(rings[0] & rings[1]) > 10 and len(rings[0] & rings[2]) > 5
    mesh_valid(tmp_path / "d.svg", 3.0)


def test_svg_unread_elements_are_named_in_one_warning(tmp_path: Path) -> None:
    body = ('<rect width="10" height="10"/><text x="1" y="1">hi</text><text>ho</text>'
            '<polyline points="20,0 30,0 30,10"/><line x1="0" y1="0" x2="5" y2="5"/>')
    with pytest.warns(DrawingWarning) as record:
        dom = quadfront.load(write(tmp_path, svg(body)))
    assert len(record) == 1
    message = str(record[0].message)
    # the open polyline lies outside the square; the line inside it is an embedded constraint
    assert "2 <text>" in message and "1 open lines outside every region" in message
    assert "<line>" not in message
    assert dom.area == pytest.approx(100.0)
    assert [c.kind for c in dom.constraints] == ["curve"]


def test_svg_errors_are_one_line(tmp_path: Path) -> None:
    with pytest.raises(DomainError, match="malformed SVG|no shape"):
        quadfront.load(write(tmp_path, "<svg><rect width="))
    with pytest.raises(DomainError, match="no shape"), pytest.warns(DrawingWarning, match="text"):
        quadfront.load(write(tmp_path, svg("<text>only words</text>")))


def test_svg_logo_example() -> None:
    path = examples.path("logo.svg")
    with pytest.warns(DrawingWarning, match="1 <text>"):
        dom = quadfront.load(path)
    assert len(dom.regions) == 3 and sorted(len(r.holes) for r in dom.regions) == [0, 1, 1]
    mesh_valid(path, 3.0)


# --- the command line --------------------------------------------------------------------------


def test_cli_meshes_drawings_by_extension(tmp_path: Path, capsys) -> None:
    out = tmp_path / "plate.vtu"
    code = main(["mesh", str(plate_dxf(tmp_path / "plate.dxf")), "--size", "5", "-o", str(out)])
    stdout, stderr = capsys.readouterr()
    assert code == 0, stderr
    assert out.is_file() and out.stat().st_size > 0
    assert "drawing units millimeters" in stdout and "wrote" in stdout
    assert stderr.strip().splitlines() == [f"warning: {tmp_path / 'plate.dxf'}: not read: 2 TEXT"]
    points, quads, _ = quadfront.io.read(out)
    assert validate.check(points, quads) == []

    code = main(["mesh", str(examples.path("logo.svg")), "--size", "4", "--json"])
    stdout, _ = capsys.readouterr()
    assert code == 0 and '"units": "px"' in stdout
