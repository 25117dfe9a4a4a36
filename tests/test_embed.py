"""Embedded constraints: points and polylines inside a region that the mesh conforms to.

Cracks with free tips, cracks from the boundary, closed interfaces, polylines and points, in a
square, a plate with a hole, the L, the gear and a two-region domain, at scales 1e-3 and 1e5:
every mesh is valid against its domain (``Mesh.validate``), every constraint vertex is a mesh
vertex and every segment a chain of mesh edges, checked here by `conforms` (written apart from
``quadfront.embed`` so the check does not share its code), and the same domain meshed without
the constraints fails that check (the tests can fail).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely

import quadfront
from quadfront import DomainError, embed, examples, io, shapes
from quadfront.cli import main
from quadfront.validate import check

SQUARE = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
PLATE = [[(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)], shapes.circle((1.0, 0.5), 0.2, 48)]


def circle(c, r, n):
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return np.column_stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)])


def mesh_edges(m) -> set:
    q = m.quads
    e = np.concatenate([q[:, [0, 1]], q[:, [1, 2]], q[:, [2, 3]], q[:, [3, 0]]])
    return set(map(tuple, np.sort(e, axis=1).tolist()))


def conforms(m, constraint) -> bool:
    """Every vertex of ``constraint`` is a mesh vertex and each segment a chain of mesh edges
    from one end to the other (an independent check, not ``quadfront.embed``)."""
    pts = m.points
    edges = mesh_edges(m)
    span = float(np.ptp(pts, axis=0).max())
    xy = np.vstack([constraint.xy, constraint.xy[:1]]) if constraint.closed else constraint.xy
    if len(xy) == 1:
        return float(np.hypot(*(pts - xy[0]).T).min()) <= 1e-12 * span
    for a, b in zip(xy[:-1], xy[1:]):
        ab = b - a
        t = (pts - a) @ ab / (ab @ ab)
        off = np.abs((pts[:, 0] - a[0]) * ab[1] - (pts[:, 1] - a[1]) * ab[0]) / np.hypot(*ab)
        tol = 1e-9 * span
        on = np.flatnonzero((off <= tol) & (t >= -tol / np.hypot(*ab)) &
                            (t <= 1 + tol / np.hypot(*ab)))
        chain = on[np.argsort(t[on])]
        if len(chain) < 2 or np.hypot(*(pts[chain[0]] - a)) > tol or \
                np.hypot(*(pts[chain[-1]] - b)) > tol:
            return False
        if any(tuple(sorted((int(u), int(v)))) not in edges for u, v in zip(chain[:-1], chain[1:])):
            return False
    return True


def meshed(domain, size, embedded, **kw):
    m = quadfront.mesh(domain, size, embed=embedded, **kw)
    assert m.validate() == []
    assert all(conforms(m, c) for c in m.constraints)
    assert embed.reasons(m.points, m.quads, m.constraints) == []
    assert len(m.constraints) >= 1
    return m


def moved(domain_rings, embedded, scale, offset):
    """The rings and constraints scaled and shifted (constraints given as arrays or Points)."""
    def f(a):
        return np.asarray(a, float) * scale + offset

    rings = [f(r) for r in domain_rings]
    out = []
    for c in embedded:
        if isinstance(c, shapely.Point):
            out.append(shapely.Point(*f([c.x, c.y])))
        else:
            out.append(f(c))
    return rings, out


CASES = {
    # name -> (domain rings or example, size, constraints)
    "crack_free_tips": ([SQUARE], 0.05, [np.array([(0.3, 0.35), (0.65, 0.6)])]),
    "crack_from_boundary": ([SQUARE], 0.05, [np.array([(0.0, 0.4), (0.45, 0.55)])]),
    "interface": ([SQUARE], 0.05, [circle((0.5, 0.5), 0.25, 32)]),
    "points": ([SQUARE], 0.05, [shapely.Point(0.33, 0.41), shapely.Point(0.71, 0.62),
                                shapely.Point(0.5, 0.5)]),
    "hole_cracks": (PLATE, 0.06, [np.array([(1.25, 0.5), (1.55, 0.56)]),
                                  np.array([(0.2, 0.1), (0.4, 0.3), (0.35, 0.6)])]),
    "hole_interface": (PLATE, 0.06, [circle((1.0, 0.5), 0.35, 40)]),
    "polyline_to_boundary": ([SQUARE], 0.05, [np.array([(0.2, 0.2), (0.5, 0.4), (0.7, 0.3),
                                                        (1.0, 0.5)])]),
    "crossing_cracks": ([SQUARE], 0.05, [np.array([(0.2, 0.2), (0.8, 0.8)]),
                                         np.array([(0.2, 0.8), (0.8, 0.2)])]),
}
SIMPLE = {"crack_free_tips", "crack_from_boundary", "interface", "points"}


@pytest.mark.parametrize("name", list(CASES))
def test_constraints_are_chains_of_mesh_edges(name: str) -> None:
    rings, size, embedded = CASES[name]
    m = meshed(rings, size, embedded)
    q = m.quality()
    assert q["sj_mean"] >= (0.85 if name in SIMPLE else 0.8)
    assert m.info["constraints"] == len(embedded)
    assert m.info["constraint_sj_mean"] is not None
    # the same domain without them does not conform: the check can fail
    plain = quadfront.mesh(rings, size)
    assert not all(conforms(plain, c) for c in m.constraints)
    assert check(plain.points, plain.quads, plain.domain, constraints=m.constraints)


@pytest.mark.parametrize("scale, offset", [(1e-3, (0.0, 0.0)), (1e5, (3e5, -2e5))])
def test_constraints_at_scale(scale: float, offset) -> None:
    embedded = [np.array([(0.25, 0.15), (0.4, 0.3), (0.35, 0.6)]),      # crack, two free tips
                np.array([(1.2, 0.5), (1.5, 0.55)]),                    # tip near the hole
                np.array([(2.0, 0.9), (1.6, 0.8)]),                     # from the boundary
                circle((0.45, 0.55), 0.12, 16),                         # an interface
                shapely.Point(1.7, 0.2)]
    rings, emb = moved(PLATE, embedded, scale, offset)
    m = meshed(rings, 0.06 * scale, emb)
    assert m.quality()["sj_mean"] >= 0.8
    assert len(m.constraint_nodes()) == len(embedded)


def test_multi_region_and_a_curve_crossing_the_shared_curve() -> None:
    # a line from the lower region across the shared curve into the upper one (no region
    # given: embedded in both), a point in the upper region
    embedded = [np.array([(0.3, 0.2), (1.7, 0.8)]), shapely.Point(1.0, 0.85)]
    m = meshed(examples.path("two_regions"), 0.05, embedded)
    assert set(np.unique(m.region).tolist()) == {0, 1}
    assert m.quality()["sj_mean"] >= 0.85


def test_the_gear_with_cracks_at_its_bore() -> None:
    gear = quadfront.load(examples.path("gear"))
    bore = gear.regions[0].holes[0]
    r = float(np.hypot(*bore[0]))
    cracks = [np.array([(r * np.cos(a), r * np.sin(a)), (0.6 * np.cos(a), 0.6 * np.sin(a))])
              for a in bore_angles(bore, 3)]
    meshed(gear, 0.04, cracks)


def bore_angles(bore, n):
    ang = np.arctan2(bore[:, 1], bore[:, 0])
    return ang[np.linspace(0, len(bore) - 1, n, endpoint=False).astype(int)]


def test_region_given_and_a_point_on_a_chord() -> None:
    # the crack's extension from its tip runs through the point: it becomes a chord vertex
    fc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [
            [[0, 0], [2, 0], [2, 1], [0, 1], [0, 0]]]}},
        {"type": "Feature", "properties": {"name": "crack", "region": 0},
         "geometry": {"type": "LineString", "coordinates": [[0, 0.5], [0.6, 0.5]]}},
        {"type": "Feature", "properties": {"name": "load"},
         "geometry": {"type": "Point", "coordinates": [1.5, 0.5]}}]}
    dom = quadfront.load(fc)
    assert [c.name for c in dom.constraints] == ["crack", "load"]
    assert dom.constraints[0].region == 0 and dom.constraints[1].region is None
    m = meshed(dom, 0.05, None)
    nodes = m.constraint_nodes()
    assert set(nodes) == {"CRACK", "LOAD"} and len(nodes["LOAD"]) == 1
    assert np.allclose(m.points[nodes["LOAD"][0]], (1.5, 0.5), atol=0, rtol=0)


def test_points_are_pinned_exactly_and_held_by_smoothing() -> None:
    pts = [shapely.Point(0.3141, 0.2718), shapely.Point(0.77, 0.51), shapely.Point(0.5, 0.97)]
    m = meshed([SQUARE], 0.05, pts)
    for p in pts:
        assert float(np.hypot(*(m.points - (p.x, p.y)).T).min()) == 0.0
    assert m.quality()["sj_mean"] >= 0.95


EDGE_CASES = {
    # a crack ending inside another one's segment, and at its vertex
    "t_junctions": [np.array([(0.2, 0.5), (0.8, 0.5)]), np.array([(0.45, 0.5), (0.5, 0.8)]),
                    np.array([(0.8, 0.5), (0.9, 0.2)])],
    # drawn twice, and overlapping along a common stretch
    "repeated": [np.array([(0.2, 0.5), (0.8, 0.5)]), np.array([(0.2, 0.5), (0.8, 0.5)]),
                 np.array([(0.1, 0.3), (0.6, 0.3)]), np.array([(0.4, 0.3), (0.9, 0.3)])],
    # a tip a fiftieth of an element from the boundary: the short chord across it
    "tip_at_the_boundary": [np.array([(0.3, 0.5), (0.999, 0.5)])],
    # a constraint along the boundary: its vertices become mesh vertices there
    "along_the_boundary": [np.array([(0.1, 0.0), (0.63, 0.0)])],
    # a spiral: chords from its inner tip land on its own turns
    "spiral": [np.column_stack([0.5 + np.linspace(0.02, 0.4, 80) * np.cos(np.linspace(0, 5 * np.pi,
                                                                                     80)),
                                0.5 + np.linspace(0.02, 0.4, 80) * np.sin(np.linspace(0, 5 * np.pi,
                                                                                     80))])],
    # nested interfaces and a crack crossing both
    "nested": [circle((0.5, 0.5), 0.3, 32), circle((0.5, 0.5), 0.15, 24),
               np.array([(0.1, 0.45), (0.9, 0.55)])],
    # points closer together than an element: the ones no vertex can take get chords
    "crowded_points": [shapely.Point(p) for p in
                       np.random.default_rng(1).uniform(0.05, 0.95, (30, 2))],
}


@pytest.mark.parametrize("name", list(EDGE_CASES))
def test_edge_cases_conform(name: str) -> None:
    m = meshed([SQUARE], 0.12 if name == "crowded_points" else 0.05, EDGE_CASES[name])
    assert m.quality()["sj_worst"] > (0.0 if name == "crowded_points" else 0.2)


@pytest.mark.parametrize("on", ["holes", "all"])
def test_boundary_layers_keep_the_constraints(on: str) -> None:
    # a crack from the hole (the layers' stacks run along it), an edge crack, a free one
    embedded = [np.array([(1.2, 0.5), (1.6, 0.5)]), np.array([(0.0, 0.5), (0.4, 0.55)]),
                np.array([(0.3, 0.2), (0.6, 0.3)])]
    m = meshed(PLATE, 0.05, embedded, boundary_layers=3, bl_on=on)
    assert m.info["layers"] == 3


# --------------------------------------------------------------------------- input forms


def test_parse_forms() -> None:
    got = embed.parse([(0.5, 0.5), [(0.1, 0.1), (0.2, 0.2)], shapely.LineString([(0, 0), (1, 1)]),
                       {"type": "Point", "coordinates": [0.3, 0.3]},
                       {"type": "Feature", "properties": {"region": 1, "name": "c"},
                        "geometry": {"type": "MultiLineString",
                                     "coordinates": [[[0, 0], [1, 0]], [[0, 1], [1, 1]]]}}])
    assert [c.kind for c in got] == ["point", "curve", "curve", "point", "curve", "curve"]
    assert got[4].region == 1 and got[4].name == "c" and got[5].name == "c"
    ring = embed.parse(circle((0, 0), 1.0, 8))[0]
    assert ring.closed and len(ring.xy) == 8
    assert embed.parse(np.array([(0.2, 0.3), (0.4, 0.5)]))[0].kind == "curve"   # one polyline


@pytest.mark.parametrize("embedded, match", [
    ([np.array([(0.5, 0.5), (1.5, 0.5)])], r"embedded constraint 0 \(constraint_0\) leaves the "
                                           r"domain near \(1, 0.5\)"),
    ([{"type": "Feature", "properties": {"region": 3},
       "geometry": {"type": "Point", "coordinates": [0.5, 0.5]}}], r"names region 3"),
    ([{"type": "Polygon", "coordinates": []}], r"is a Polygon; an embedded constraint"),
    ([np.array([(0.5, 0.5), (0.5, 0.5)])], r"fewer than two distinct points"),
    ([np.array([(0.5, np.nan), (0.6, 0.5)])], r"non-finite"),
    (["abc"], r"not a point, a polyline"),
])
def test_bad_constraints_are_refused_in_one_line(embedded, match: str) -> None:
    with pytest.raises(DomainError, match=match):
        quadfront.mesh([SQUARE], 0.1, embed=embedded)


def test_a_curve_naming_another_region_is_refused() -> None:
    fc = json.loads(Path(examples.path("two_regions")).read_text())
    fc["features"].append({"type": "Feature", "properties": {"region": 1},
                           "geometry": {"type": "LineString",
                                        "coordinates": [[0.5, 0.1], [0.6, 0.2]]}})
    with pytest.raises(DomainError, match=r"leaves region 1 near"):
        quadfront.load(fc)


# --------------------------------------------------------------------------- output


def geojson_plate(tmp_path: Path) -> Path:
    fc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {},
         "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [4, 0], [4, 2], [0, 2], [0, 0]],
                                                         [[2.3, 1], [2, 1.3], [1.7, 1], [2, 0.7],
                                                          [2.3, 1]]]}},
        {"type": "Feature", "properties": {"name": "crack"},
         "geometry": {"type": "LineString", "coordinates": [[0, 1], [0.8, 1.1], [1.2, 1.0]]}},
        {"type": "Feature", "properties": {"name": "gauge"},
         "geometry": {"type": "Point", "coordinates": [3.2, 1.5]}}]}
    path = tmp_path / "plate.geojson"
    path.write_text(json.dumps(fc))
    return path


def test_cli_writes_node_sets_for_the_constraints(capsys, tmp_path: Path) -> None:
    src = geojson_plate(tmp_path)
    out = tmp_path / "plate.inp"
    assert main(["mesh", str(src), "--size", "0.1", "-o", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert "2 embedded constraints" in stdout and "quads on them" in stdout
    text = out.read_text()
    sets = _nsets(text)
    assert {"NS_CRACK", "NS_GAUGE", "NS_BOUNDARY"} <= set(sets)
    points, quads, _ = io.read(out)
    crack = points[np.array(sets["NS_CRACK"]) - 1]
    # the crack's nodes lie on it, from its start on the boundary to its free tip
    line = shapely.LineString([(0, 1), (0.8, 1.1), (1.2, 1.0)])
    assert max(line.distance(shapely.Point(p)) for p in crack) < 1e-9
    assert {(0.0, 1.0), (0.8, 1.1), (1.2, 1.0)} <= set(map(tuple, crack.tolist()))
    assert np.allclose(points[sets["NS_GAUGE"][0] - 1], (3.2, 1.5))
    # the mesh file checked against the domain with its constraints
    assert main(["quality", str(out), "--domain", str(src)]) == 0
    assert "VALID" in capsys.readouterr().out


def _nsets(text: str) -> dict[str, list[int]]:
    sets: dict[str, list[int]] = {}
    name = None
    for line in text.splitlines():
        if line.startswith("*"):
            name = line.split("nset=")[1].strip() if line.startswith("*Nset") else None
        elif name:
            sets.setdefault(name, []).extend(int(v) for v in line.split(","))
    return sets


def test_quality_with_domain_flags_a_mesh_ignoring_the_constraints(capsys,
                                                                   tmp_path: Path) -> None:
    src = geojson_plate(tmp_path)
    plain = quadfront.mesh(quadfront.Domain(quadfront.load(src).regions), 0.1)
    out = plain.write(tmp_path / "plain.inp")
    assert main(["quality", str(out), "--domain", str(src)]) == 1
    assert "embedded constraint 0 (crack)" in capsys.readouterr().out


@pytest.mark.parametrize("ext", [".vtu", ".msh"])
def test_line_cells_carry_the_constraints(tmp_path: Path, ext: str) -> None:
    import meshio

    m = meshed(geojson_plate(tmp_path), 0.1, None)
    out = m.write(tmp_path / f"m{ext}")
    back = meshio.read(out, file_format="gmsh" if ext == ".msh" else None)
    lines = [b for b in back.cells if b.type == "line"]
    assert len(lines) == 1 and len(lines[0].data) == len(m.constraint_edges)
    if ext == ".msh":
        assert back.field_data["crack"][1] == 1
    else:
        assert set(back.cell_data["constraint"][1].tolist()) == {0}
    p, q, r = io.read(out)     # quadfront reads the quads and regions back
    assert len(q) == len(m.quads) and r is not None and set(r.tolist()) == {0}


# --------------------------------------------------------------------------- drawings


def test_dxf_open_line_inside_a_loop_is_embedded(tmp_path: Path) -> None:
    ezdxf = pytest.importorskip("ezdxf")
    doc = ezdxf.new()
    msp = doc.modelspace()
    msp.add_lwpolyline([(0, 0), (10, 0), (10, 5), (0, 5)], close=True)
    msp.add_circle((7, 2.5), 1.0)
    msp.add_line((0, 2.5), (3, 2.5), dxfattribs={"layer": "CRACK"})
    msp.add_lwpolyline([(3, 4), (4.5, 3.5), (5, 4.2)], dxfattribs={"layer": "SCRIBE"})
    doc.saveas(tmp_path / "c.dxf")
    dom = quadfront.load(tmp_path / "c.dxf")
    assert sorted(c.name for c in dom.constraints) == ["CRACK", "SCRIBE"]
    m = meshed(dom, 0.25, None)
    assert set(m.constraint_nodes()) == {"CRACK", "SCRIBE"}
    plain = quadfront.mesh(quadfront.Domain(dom.regions), 0.25)
    assert check(plain.points, plain.quads, dom)      # the domain's own constraints checked
