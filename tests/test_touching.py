"""Touching rings (OGC-valid at single points): accepted, meshed validly, the point one vertex.

A hole touching the exterior or another hole at a point, a ring touching itself (an inverted
hole, two lobes meeting at a point) and MultiPolygon parts meeting at a corner are valid input;
crossing, nesting or running along each other is not, and is refused in one line naming the
ring and the point.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import MultiPolygon, Polygon, box

import quadfront
from quadfront import DomainError
from quadfront._touching import split
from quadfront.cli import main
from quadfront.geometry import cell_areas
from quadfront.validate import assert_valid

SQUARE = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
NOTCH = box(0, 0, 1, 1).difference(Polygon([(1, 0.5), (0.6, 0.4), (0.6, 0.6)]))

# name -> (domain, element size, touching points, number of user regions)
CASES = {
    # a hole touching the exterior at one point (what shapely's difference makes of a notch)
    "notch": (NOTCH, 0.1, [(1.0, 0.5)], 1),
    # two holes touching each other at a point
    "two_holes": (Polygon([(0, 0), (3, 0), (3, 2), (0, 2)],
                          [[(0.5, 0.5), (1.5, 1), (0.5, 1.5)], [(1.5, 1), (2.5, 0.5), (2.5, 1.5)]]),
                  0.15, [(1.5, 1.0)], 1),
    # a hole touching the exterior at a corner of the exterior (wedges of 11 and 45 degrees)
    "hole_at_corner": ([SQUARE, [(0, 0), (0.5, 0.1), (0.5, 0.5)]], 0.08, [(0.0, 0.0)], 1),
    # a hole touching the exterior at a vertex of both, not at the end of an edge of the hole
    "hole_vertex_on_edge": ([SQUARE, [(1, 0.3), (0.5, 0.2), (0.4, 0.5), (0.6, 0.7)]], 0.08,
                            [(1.0, 0.3)], 1),
    # an inverted hole: the exterior ring visits (2, 4) twice (GEOS calls it a ring
    # self-intersection; the ESRI model and quadfront accept it)
    "inverted_hole": ([(0, 0), (4, 0), (4, 4), (2, 4), (3, 2), (1, 2), (2, 4), (0, 4)], 0.3,
                      [(2.0, 4.0)], 1),
    # the same domain in OGC form: a hole touching the exterior at (2, 4)
    "inverted_hole_ogc": ([[(0, 0), (4, 0), (4, 4), (0, 4)], [(2, 4), (3, 2), (1, 2)]], 0.3,
                          [(2.0, 4.0)], 1),
    # an exterior ring through one point twice: two lobes meeting at (1, 1)
    "figure_eight": ([(0, 0), (2, 0), (1, 1), (2, 2), (0, 2), (1, 1)], 0.15, [(1.0, 1.0)], 1),
    # a vertex of the exterior lying on another of its edges
    "vertex_on_own_edge": ([(0, 0), (2, 0), (2, 2), (1, 0), (0, 2)], 0.15, [(1.0, 0.0)], 1),
    # MultiPolygon parts meeting at a corner
    "squares_at_corner": (MultiPolygon([box(0, 0, 1, 1), box(1, 1, 2, 2)]), 0.1, [(1.0, 1.0)], 2),
    # a hole touching the exterior at two points: the interior falls in two parts
    "hole_touching_twice": ([SQUARE, [(1, 0.3), (0.2, 0.5), (1, 0.7), (0.6, 0.5)]], 0.08,
                            [(1.0, 0.3), (1.0, 0.7)], 1),
    # four holes touching in a ring round an island (OGC calls the interior disconnected;
    # each part is meshed)
    "ring_of_holes": ([[(0, 0), (5, 0), (5, 5), (0, 5)], [(1, 2), (1, 3), (2, 3), (2, 2)],
                       [(2, 1), (2, 2), (3, 2), (3, 1)], [(3, 2), (3, 3), (4, 3), (4, 2)],
                       [(2, 3), (2, 4), (3, 4), (3, 3)]], 0.3,
                      [(2.0, 2.0), (3.0, 2.0), (2.0, 3.0), (3.0, 3.0)], 1),
    # a hole touching the exterior at (5, 4) and another hole at (4, 4), beside a second part:
    # the second chord ends inside an edge the first one split
    "touch_chain": (shapely.from_wkt(
        "MULTIPOLYGON (((1 1, 1 5, 0 5, 0 9, 3 9, 3 8, 4 8, 4 6, 7 6, 7 7, 6 7, 6 9, 9 9, 9 5,"
        " 5 5, 5 4, 8 4, 8 3, 6 3, 6 2, 5 2, 5 0, 3 0, 3 2, 2 2, 2 0, 0 0, 0 1, 1 1),"
        " (4 4, 4 3, 5 3, 5 4, 4 4), (4 5, 3 5, 3 6, 2 6, 2 4, 4 4, 4 5)),"
        " ((6 2, 9 2, 9 0, 7 0, 7 1, 6 1, 6 2)))"), 0.2, [(4.0, 4.0), (5.0, 4.0)], 2),
}


def _wedges(dom: quadfront.Domain, p: np.ndarray) -> list[float]:
    """The angles (degrees) of the region's wedges at ``p`` (rings stored region on the left)."""
    rays = []
    for _, _, ring in dom.rings():
        for k in np.flatnonzero((ring == p).all(axis=1)).tolist():
            for q, leaves in ((ring[(k + 1) % len(ring)], True), (ring[k - 1], False)):
                rays.append((math.atan2(q[1] - p[1], q[0] - p[0]), leaves))
    rays.sort()
    return [math.degrees((rays[(i + 1) % len(rays)][0] - a) % (2 * math.pi))
            for i, (a, leaves) in enumerate(rays) if leaves]


def _corners_at(m: quadfront.Mesh, v: int) -> list[float]:
    out = []
    for q in m.quads[(m.quads == v).any(axis=1)]:
        k = int(np.flatnonzero(q == v)[0])
        a, b = m.points[q[(k + 1) % 4]] - m.points[v], m.points[q[k - 1]] - m.points[v]
        out.append(math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], a @ b)))
    return out


def _check(m: quadfront.Mesh, src, touching, n_regions: int) -> None:
    dom = quadfront.load(src)
    assert_valid(m.points, m.quads, dom)
    for p in touching:
        at = np.hypot(*(m.points - np.asarray(p)).T)
        assert int((at == 0.0).sum()) == 1, f"{p} is {int((at == 0).sum())} mesh vertices"
        assert int((at < 1e-9).sum()) == 1
        # the quads there are as good as the wedges allow: no wedge is cut into slivers
        wedges = _wedges(dom, np.asarray(p, float))
        assert len(wedges) >= 2
        corners = _corners_at(m, int(np.flatnonzero(at == 0.0)[0]))
        assert min(corners) >= 0.9 * min(min(wedges), 45.0), (wedges, corners)
    area = float(cell_areas(m.points, m.quads).sum())
    assert area == pytest.approx(dom.area, rel=5e-3)
    assert sorted(np.unique(m.region).tolist()) == list(range(n_regions))
    if n_regions == 1:
        assert "shared" not in set(m.boundary_tag.tolist())  # the chords are internal
    else:
        for r in range(n_regions):  # each part covers its own region
            part = float(cell_areas(m.points, m.quads[m.region == r]).sum())
            assert part == pytest.approx(dom.regions[r].area, rel=5e-3)


@pytest.mark.parametrize("policy", ["rules", "sl", "rl"])
@pytest.mark.parametrize("name", list(CASES))
def test_touching_domains_mesh_validly(name: str, policy: str) -> None:
    src, size, touching, n_regions = CASES[name]
    m = quadfront.mesh(src, size, policy=policy)
    _check(m, src, touching, n_regions)
    assert m.quality()["sj_worst"] > 0.1


def test_touching_is_checked_in_any_frame() -> None:
    """The same notch 1e-6 across and 1e7 across, far from the origin: the same topology."""
    ring_sets = [[np.asarray(NOTCH.exterior.coords)[:-1]],
                 [np.asarray(h.coords)[:-1] for h in NOTCH.interiors]]
    for scale, offset in ((1e-6, 0.0), (1e7, 3e7)):
        rings = [r * scale + offset for group in ring_sets for r in group]
        m = quadfront.mesh(rings, 0.1 * scale)
        _check(m, rings, [(1.0 * scale + offset, 0.5 * scale + offset)], 1)


def test_pieces_share_the_chords_exactly() -> None:
    dom = quadfront.load(NOTCH)
    pieces, owner = split(dom, 0.1)
    assert len(pieces.regions) == 2 and owner.tolist() == [0, 0]
    polys = [r.to_shapely() for r in pieces.regions]
    assert all(p.is_valid for p in polys)
    assert sum(p.area for p in polys) == pytest.approx(dom.area, rel=1e-12)
    common = shapely.intersection(polys[0].boundary, polys[1].boundary)
    chord = [g for g in shapely.get_parts(shapely.line_merge(common)) if g.geom_type == "LineString"]
    assert len(chord) == 1
    a, b = np.asarray(chord[0].coords)[[0, -1]]
    keys = [set(map(tuple, np.asarray(r.exterior).tolist())) for r in pieces.regions]
    assert all(tuple(a) in k and tuple(b) in k for k in keys)  # bitwise in both pieces
    assert all((1.0, 0.5) in k for k in keys)  # the touching point is a corner of both
    # clear of the touching point by more than an element size
    assert shapely.distance(chord[0], shapely.Point(1, 0.5)) > 0.1


def test_a_domain_without_touches_is_its_own_piece() -> None:
    dom = quadfront.load([SQUARE, [(0.2, 0.2), (0.4, 0.2), (0.3, 0.4)]])
    pieces, owner = split(dom, 0.1)
    assert pieces.regions == dom.regions and owner.tolist() == [0]


BAD = [
    ([SQUARE, [(0.5, 0.5), (1.5, 0.5), (1.5, 0.6)]],
     r"^ring 1 \(hole 0\) of region 0 crosses the exterior near \(1, 0\.55\)$"),
    ([SQUARE, [(1, 0.2), (0.5, 0.2), (0.5, 0.6), (1, 0.6)]],
     r"^ring 1 \(hole 0\) of region 0 touches the exterior along a segment near \(1, 0\.2\)$"),
    ([SQUARE, [(0.1, 0.1), (0.5, 0.1), (0.5, 0.5), (0.1, 0.5)],
      [(0.5, 0.2), (0.8, 0.2), (0.8, 0.4), (0.5, 0.4)]],
     r"^ring 2 \(hole 1\) of region 0 touches ring 1 \(hole 0\) along a segment near \(0\.5, 0\.4\)$"),
    ([(0, 0), (1, 1), (1, 0), (0, 1)],
     r"^ring 0 \(exterior\) of region 0 crosses itself near \(0\.5, 0\.5\)$"),
    # a bow-tie whose crossing is a vertex: the two passes cross there
    ([(0, 0), (0.5, 0.5), (1, 1), (1, 0), (0.5, 0.5), (0, 1)],
     r"^ring 0 \(exterior\) of region 0 crosses itself near \(0\.5, 0\.5\)$"),
    # an inner loop of the same orientation as the exterior: the region would count twice
    ([(0, 0), (4, 0), (4, 4), (2, 4), (1, 2), (3, 2), (2, 4), (0, 4)],
     r"^ring 0 \(exterior\) of region 0 crosses itself near \(2, 4\)$"),
    # a self-touching ring that also crosses itself elsewhere
    ([(0, 0), (4, 0), (4, 4), (2, 4), (3, 2), (1, 2), (2, 4), (0, 4), (0, 3), (-1, 2), (2, 2.5),
      (0, 1)], r"^ring 0 \(exterior\) of region 0 crosses itself near \(1\.33333"),
    ([SQUARE, [(1, 0.5), (1.5, 0.5), (1.5, 1.5), (1, 1.5)]],
     r"^ring 1 \(hole 0\) of region 0 lies outside the exterior, touching it near \(1, 0\.5\)$"),
]


@pytest.mark.parametrize("src, match", BAD)
def test_invalid_touching_input_is_refused(src, match) -> None:
    with pytest.raises(DomainError, match=match):
        quadfront.load(src)


def test_shapely_agrees_on_what_is_valid() -> None:
    """The OGC-valid cases above are valid for shapely; the refused ones are not."""
    for name in ("notch", "two_holes", "hole_at_corner", "inverted_hole_ogc", "squares_at_corner"):
        src = CASES[name][0]
        geom = src if isinstance(src, shapely.Geometry) else Polygon(src[0], src[1:])
        assert geom.is_valid, name
    for src, _ in BAD[:3]:
        assert not Polygon(src[0], src[1:]).is_valid


def test_cli_meshes_the_notch(tmp_path: Path, capsys) -> None:
    path = tmp_path / "notch.geojson"
    path.write_text(json.dumps(shapely.geometry.mapping(NOTCH)))
    out = tmp_path / "out.msh"
    code = main(["mesh", str(path), "--size", "0.1", "-o", str(out)])
    stdout, err = capsys.readouterr()
    assert code == 0, err
    assert out.stat().st_size > 0 and len(stdout.strip().splitlines()) == 1
    from quadfront import io

    pts, quads, region = io.read(out)[:3]
    assert_valid(pts, quads, NOTCH)


def test_cli_refuses_a_hole_crossing_the_shell(tmp_path: Path, capsys) -> None:
    path = tmp_path / "bad.geojson"
    bad = {"type": "Polygon", "coordinates": [SQUARE + SQUARE[:1],
                                              [(0.5, 0.5), (1.5, 0.5), (1.5, 0.6), (0.5, 0.5)]]}
    path.write_text(json.dumps(bad))
    out = tmp_path / "out.msh"
    code = main(["mesh", str(path), "--size", "0.1", "-o", str(out)])
    _, err = capsys.readouterr()
    assert code == 2 and not out.exists()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "ring 1 (hole 0) of region 0 crosses the exterior near (1, 0.55)" in lines[0]


@pytest.mark.parametrize("seed", range(6))
def test_unions_of_grid_cells(seed: int) -> None:
    """Cells of a random grid merged by shapely: parts and holes touching at corners."""
    rng = np.random.default_rng(seed)
    n = 7
    cells = rng.random((n, n)) < 0.6
    geom = shapely.union_all([box(i, j, i + 1, j + 1) for i in range(n) for j in range(n)
                              if cells[i, j]])
    size = [0.35, 0.5, 0.9][seed % 3]
    dom = quadfront.load(geom)
    m = quadfront.mesh(geom, size)
    assert_valid(m.points, m.quads, dom)
    assert float(cell_areas(m.points, m.quads).sum()) == pytest.approx(dom.area, rel=5e-3)
    pts = np.concatenate([np.asarray(r) for reg in dom.regions for r in reg.rings])
    corners, count = np.unique(pts, axis=0, return_counts=True)
    for p in corners[count > 1]:  # every point where the boundary passes twice: one vertex
        assert int((np.hypot(*(m.points - p).T) == 0).sum()) == 1


def test_boundary_tags_follow_the_user_rings() -> None:
    """The notch's hole edges stay "hole" although the pieces' exteriors run along them."""
    m = quadfront.mesh(NOTCH, 0.1)
    hole = shapely.LineString([(1, 0.5), (0.6, 0.4), (0.6, 0.6), (1, 0.5)])
    shell = box(0, 0, 1, 1).exterior
    for tag, ring in (("hole", hole), ("outer", shell)):
        e = m.boundary_edges[m.boundary_tag == tag]
        assert len(e) > 0
        mid = shapely.points(m.points[e].mean(axis=1))
        assert shapely.distance(mid, ring).max() < 1e-12
    assert set(m.boundary_tag.tolist()) == {"hole", "outer"}  # no chord is listed


def test_a_chord_across_the_wedge_when_no_other_fits(monkeypatch) -> None:
    """With no chord to the far side, the last resort cuts across a wedge at the touching
    point; the mesh is still valid."""
    from quadfront import _touching

    monkeypatch.setattr(_touching, "_candidates", lambda *a, **k: [])
    for name in ("notch", "two_holes", "inverted_hole", "touch_chain"):
        src, size, touching, n_regions = CASES[name]
        _check(quadfront.mesh(src, size), src, touching, n_regions)
