"""``.xdmf`` in the layout dolfinx reads (grids mesh / cell_tags / facet_tags, arrays in an
``.h5`` beside it) and the tag numbering of ``quadfront.tags``, read back independently with
ElementTree and h5py."""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest
from shapely.geometry import Point, box

import quadfront
from quadfront import io
from quadfront.tags import facet_tags
from quadfront.topology import boundary_edges

HOLES = ((1.0, 1.5, 0.5), (3.0, 1.5, 0.4))


def read_grids(path: Path) -> tuple[dict, dict]:
    """{grid name: {"type", "nodes", "topology", "values"}} and the Information JSON tables."""
    domain = ET.parse(path).getroot().find("Domain")
    grids = {}
    with h5py.File(path.with_suffix(".h5"), "r") as h5:
        def data(item):
            name, _, inner = item.text.strip().partition(":")
            assert name == path.with_suffix(".h5").name and item.get("Format") == "HDF"
            arr = np.asarray(h5[inner])
            assert list(arr.shape) == [int(d) for d in item.get("Dimensions").split()]
            return arr

        for grid in domain.findall("Grid"):
            topo = grid.find("Topology")
            entry = {"type": topo.get("TopologyType"), "nodes": int(topo.get("NodesPerElement")),
                     "topology": data(topo.find("DataItem"))}
            assert int(topo.get("NumberOfElements")) == len(entry["topology"])
            geom = grid.find("Geometry/DataItem")
            if geom is not None:
                entry["geometry"] = data(geom)
            for attr in grid.findall("Attribute"):
                assert attr.get("Center") == "Cell"
                entry[attr.get("Name")] = data(attr.find("DataItem"))
            grids[grid.get("Name")] = entry
    info = {i.get("Name"): json.loads(i.get("Value")) for i in domain.findall("Information")}
    return grids, info


def plate() -> quadfront.Mesh:
    dom = box(0, 0, 4, 3)
    for x, y, r in HOLES:
        dom = dom.difference(Point(x, y).buffer(r, 32))
    m = quadfront.mesh(dom, size=0.25)
    assert m.validate() == []
    return m


def test_plate_with_holes_tags(tmp_path: Path) -> None:
    m = plate()
    path = m.write(tmp_path / "plate.xdmf")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plate.h5", "plate.xdmf"]
    grids, info = read_grids(path)
    assert list(grids) == ["mesh", "cell_tags", "facet_tags"]
    mesh, cells, facets = grids["mesh"], grids["cell_tags"], grids["facet_tags"]
    assert (mesh["type"], cells["type"], facets["type"]) == ("Quadrilateral",) * 2 + ("PolyLine",)
    np.testing.assert_array_equal(mesh["geometry"], m.points)
    np.testing.assert_array_equal(mesh["topology"], m.quads)
    np.testing.assert_array_equal(mesh["region"], m.region)
    np.testing.assert_array_equal(cells["topology"], m.quads)
    np.testing.assert_array_equal(cells["cell_tags"], m.region + 1)
    assert info == {"facet_tag_names": {"outer": 1, "hole0": 2, "hole1": 3},
                    "cell_tag_names": {"region0": 1}}
    edges, values = facets["topology"], facets["facet_tags"]
    assert facets["nodes"] == 2 and values.dtype == np.int32
    # exactly the boundary edges, each once
    key = np.sort(edges, axis=1)
    want = np.sort(boundary_edges(m.quads), axis=1)
    assert len(np.unique(key, axis=0)) == len(key) == len(want)
    np.testing.assert_array_equal(np.unique(key, axis=0), np.unique(want, axis=0))
    mid = 0.5 * (m.points[edges[:, 0]] + m.points[edges[:, 1]])
    for j, (x, y, r) in enumerate(HOLES):
        d = np.hypot(*(mid[values == 2 + j] - [x, y]).T)
        assert len(d) and np.all(np.abs(d - r) < 0.1 * 0.25)
    outer = mid[values == 1]
    assert np.all(np.minimum.reduce([outer[:, 0], 4 - outer[:, 0], outer[:, 1],
                                     3 - outer[:, 1]]) < 1e-9)
    p, q, r = io.read(path)
    np.testing.assert_array_equal(p, m.points)
    np.testing.assert_array_equal(q, m.quads)
    np.testing.assert_array_equal(r, m.region)


def test_two_regions_shared_curve(tmp_path: Path) -> None:
    m = quadfront.mesh(quadfront.examples.path("two_regions"), size=0.1)
    assert m.validate() == []
    grids, info = read_grids(m.write(tmp_path / "two.xdmf"))
    assert info["facet_tag_names"] == {"outer": 1, "shared0_1": 2}
    assert info["cell_tag_names"] == {"region0": 1, "region1": 2}
    np.testing.assert_array_equal(np.unique(grids["cell_tags"]["cell_tags"]), [1, 2])
    edges, values = grids["facet_tags"]["topology"], grids["facet_tags"]["facet_tags"]
    shared = {tuple(sorted(e)) for e in edges[values == 2].tolist()}
    sides = {}
    for q, quad in enumerate(m.quads.tolist()):
        for a, b in zip(quad, quad[1:] + quad[:1]):
            sides.setdefault(tuple(sorted((a, b))), set()).add(int(m.region[q]))
    assert shared == {e for e, regions in sides.items() if regions == {0, 1}}
    assert len(edges[values == 1]) == len(boundary_edges(m.quads))


def grid_with_hole_and_regions() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 4 x 3 grid of unit quads without cell (1, 1); region 1 for x >= 2."""
    xs, ys = np.meshgrid(np.arange(5.0), np.arange(4.0))
    points = np.column_stack([xs.ravel(), ys.ravel()])
    quads, region = [], []
    for j in range(3):
        for i in range(4):
            if (i, j) != (1, 1):
                a = j * 5 + i
                quads.append([a, a + 1, a + 6, a + 5])
                region.append(int(i >= 2))
    return points, np.array(quads), np.array(region, np.int32)


def test_without_a_domain_loops_name_the_rings(tmp_path: Path) -> None:
    points, quads, region = grid_with_hole_and_regions()
    ft = facet_tags(points, quads, region)
    assert ft.names == {"outer": 1, "hole0": 2, "shared0_1": 3}
    assert len(ft.of("outer")) == 14 and len(ft.of("hole0")) == 4 and len(ft.of("shared0_1")) == 2
    hole_mid = points[ft.of("hole0")].mean(axis=1)
    np.testing.assert_allclose(np.sort(np.abs(hole_mid - [1.5, 1.5]).sum(axis=1)), [0.5] * 4)
    io.write(tmp_path / "g.xdmf", points, quads, region=region)
    grids, info = read_grids(tmp_path / "g.xdmf")
    assert info["facet_tag_names"] == ft.names
    np.testing.assert_array_equal(grids["facet_tags"]["facet_tags"], ft.values)


@pytest.mark.parametrize("scale, offset", [(1e-6, 1e7), (1e7, 0.0)])
def test_tags_at_any_scale(scale: float, offset: float) -> None:
    points, quads, region = grid_with_hole_and_regions()
    points = points * scale + offset
    ft = facet_tags(points, quads, region)
    assert ft.names == {"outer": 1, "hole0": 2, "shared0_1": 3}
    assert [len(ft.of(n)) for n in ft.names] == [14, 4, 2]
    dom = box(offset, offset, offset + 2e-6, offset + 1e-6) if scale < 1 else None
    if dom is not None:  # with a domain: a tiny plate with a hole, far from the origin
        h = 1e-7
        hole = Point(offset + 1e-6, offset + 0.5e-6).buffer(0.2e-6, 32)
        m = quadfront.mesh(dom.difference(hole), size=h)
        assert m.validate() == []
        tags = m.facet_tags()
        assert tags.names == {"outer": 1, "hole0": 2}
        mid = m.points[tags.of("hole0")].mean(axis=1)
        d = np.hypot(*(mid - [offset + 1e-6, offset + 0.5e-6]).T)
        assert np.all(np.abs(d - 0.2e-6) < 0.1 * h)
        assert len(tags.of("outer")) + len(tags.of("hole0")) == len(boundary_edges(m.quads))


def test_other_boundary_tags_get_their_own_values() -> None:
    points, quads, region = grid_with_hole_and_regions()
    crack = np.array([[5, 6], [15, 16]])  # an interior edge and a boundary edge of the left side
    tags = np.array(["crack", "crack"])
    ft = facet_tags(points, quads, region, boundary_edges=crack, boundary_tag=tags)
    assert ft.names == {"outer": 1, "hole0": 2, "shared0_1": 3, "crack": 4}
    np.testing.assert_array_equal(ft.of("crack"), crack)
    key = {tuple(sorted(e)) for e in ft.edges.tolist()}
    assert len(key) == len(ft.edges)  # an edge has one tag
    assert len(ft.of("outer")) == 13  # the top edge (15, 16) is a crack now


def test_failed_write_leaves_nothing(tmp_path: Path, monkeypatch) -> None:
    points, quads, region = grid_with_hole_and_regions()

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(h5py, "File", broken)
    with pytest.raises(quadfront.QuadfrontError, match="No space left"):
        io.write(tmp_path / "g.xdmf", points, quads, region=region)
    assert list(tmp_path.iterdir()) == []
