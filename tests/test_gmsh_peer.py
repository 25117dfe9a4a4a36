"""Gmsh as peer and teacher: all-quad routes, conformal regions, timeout, fixed seeds."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pytest

from quadfront.bench.gmsh_peer import gmsh_available, gmsh_quad_mesh
from quadfront.domain import Domain, Region
from quadfront.errors import OptionError, SizeError
from quadfront.geometry import polygon_area, cell_areas
from quadfront.shapes import circle

pytest.importorskip("gmsh")

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def edge_counts(cells: np.ndarray) -> dict[tuple[int, int], int]:
    counts: dict[tuple[int, int], int] = {}
    for cell in cells.tolist():
        for a, b in zip(cell, cell[1:] + cell[:1]):
            key = (min(a, b), max(a, b))
            counts[key] = counts.get(key, 0) + 1
    return counts


def square_with_hole() -> Domain:
    return Domain((Region(SQUARE, (circle((0.5, 0.5), 0.2, 48, clockwise=True),)),))


def two_regions() -> tuple[Domain, np.ndarray]:
    """Left and right of a sine-shaped curve x = 0.5 + 0.15 sin(pi y), sharing it."""
    y = np.linspace(0.0, 1.0, 21)
    curve = np.c_[0.5 + 0.15 * np.sin(np.pi * y), y]
    left = np.vstack([[0.0, 0.0], curve, [0.0, 1.0]])
    right = np.vstack([[1.0, 0.0], [1.0, 1.0], curve[::-1]])
    return Domain((Region(left), Region(right))), curve


def assert_valid_quads(points: np.ndarray, quads: np.ndarray, area: float) -> None:
    assert points.dtype == np.float64 and points.shape[1] == 2
    assert quads.dtype == np.int64 and quads.shape[1] == 4
    assert np.array_equal(np.unique(quads), np.arange(len(points))), "unused or missing nodes"
    assert np.all(cell_areas(points, quads) > 0), "quads not counter-clockwise"
    assert cell_areas(points, quads).sum() == pytest.approx(area, rel=1e-9)
    assert len(np.unique(points, axis=0)) == len(points), "duplicate coincident nodes"
    assert max(edge_counts(quads).values()) <= 2, "an edge is shared by more than two quads"


@dataclass
class FakeSeeds:
    """The part of quadfront.seeding.Seeds that gmsh_quad_mesh reads."""

    points: np.ndarray
    loops: list[list[np.ndarray]]
    corner: np.ndarray


def square_with_hole_seeds() -> tuple[Domain, FakeSeeds]:
    side = np.linspace(0.0, 1.0, 11)[:-1]
    outer = np.vstack(
        [
            np.c_[side, 0 * side],
            np.c_[1 + 0 * side, side],
            np.c_[1 - side, 1 + 0 * side],
            np.c_[0 * side, 1 - side],
        ]
    )
    hole = circle((0.5, 0.5), 0.2, 24, clockwise=True)
    points = np.vstack([outer, hole])
    corner = np.zeros(len(points), dtype=bool)
    corner[[0, 10, 20, 30]] = True
    loops = [[np.arange(40), np.arange(40, 64)]]
    return Domain((Region(SQUARE, (hole,)),)), FakeSeeds(points, loops, corner)


def test_gmsh_available() -> None:
    assert gmsh_available()


def test_square_with_hole_subdivision_is_all_quad() -> None:
    domain = square_with_hole()
    size = 0.025
    points, quads, info = gmsh_quad_mesh(domain, size)
    area = 1.0 + polygon_area(domain.regions[0].holes[0])
    assert_valid_quads(points, quads, area)
    assert info["all_quad"] and info["triangles"] == 0
    assert info["route"] == "subdivision" and info["mesh_size"] == 2 * size
    assert 0.5 < len(quads) * size**2 / area < 2.5
    assert info["time_s"] > 0 and info["gmsh_version"].startswith("4.")
    # every domain vertex is a mesh vertex at its exact coordinates
    rows = {tuple(p) for p in points.tolist()}
    assert all(tuple(v) in rows for v in np.vstack([SQUARE, domain.regions[0].holes[0]]).tolist())


def test_recombine_route_reports_triangles() -> None:
    points, quads, info = gmsh_quad_mesh(square_with_hole(), 0.05, route="recombine")
    assert info["triangles"] == len(info["triangle_cells"])
    assert info["all_quad"] == (info["triangles"] == 0)
    assert np.all(cell_areas(points, quads) > 0)


def test_quasi_route_gives_quads() -> None:
    domain = square_with_hole()
    points, quads, info = gmsh_quad_mesh(domain, 0.1, route="quasi")
    assert info["route"] == "quasi" and len(quads) > 0
    assert np.all(cell_areas(points, quads) > 0)


def test_two_regions_share_a_curved_edge_conformally() -> None:
    domain, curve = two_regions()
    points, quads, info = gmsh_quad_mesh(domain, 0.05)
    assert_valid_quads(points, quads, 1.0)
    region = info["region"]
    assert set(region.tolist()) == {0, 1}
    left_nodes, right_nodes = set(quads[region == 0].ravel()), set(quads[region == 1].ravel())
    index = {tuple(p): i for i, p in enumerate(points.tolist())}
    curve_nodes = [index[tuple(p)] for p in curve.tolist()]
    assert set(curve_nodes) <= left_nodes & right_nodes
    assert len(left_nodes & right_nodes) > len(curve)  # the subdivision midpoints too
    # the boundary of the union is the unit square's: nothing open along the curve
    boundary = [e for e, c in edge_counts(quads).items() if c == 1]
    length = sum(np.linalg.norm(points[a] - points[b]) for a, b in boundary)
    assert length == pytest.approx(4.0, rel=1e-12)


def test_timeout_kills_a_long_run() -> None:
    domain = Domain((Region(SQUARE),))
    start = time.perf_counter()
    with pytest.raises(TimeoutError, match="within"):
        gmsh_quad_mesh(domain, 5e-4, timeout=0.5)
    assert time.perf_counter() - start < 5.0


def test_timeout_run_matches_in_process_run() -> None:
    domain = square_with_hole()
    points, quads, _ = gmsh_quad_mesh(domain, 0.05)
    points_t, quads_t, info = gmsh_quad_mesh(domain, 0.05, timeout=60)
    assert info["all_quad"]
    assert np.array_equal(quads, quads_t) and np.allclose(points, points_t)


def test_repeated_calls_are_independent() -> None:
    domain = square_with_hole()
    first = gmsh_quad_mesh(domain, 0.1, route="recombine")
    gmsh_quad_mesh(domain, 0.05)
    again = gmsh_quad_mesh(domain, 0.1, route="recombine")
    assert np.array_equal(first[1], again[1])


@pytest.mark.parametrize("route", ["recombine", "subdivision"])
def test_seeds_are_the_mesh_boundary(route: str) -> None:
    domain, seeds = square_with_hole_seeds()
    points, quads, info = gmsh_quad_mesh(domain, 0.1, route=route, seeds=seeds)
    n = len(seeds.points)
    assert np.array_equal(points[:n], seeds.points)  # bitwise, in seed order
    cells = [quads] + ([info["triangle_cells"]] if info["triangles"] else [])
    counts: dict[tuple[int, int], int] = {}
    for c in cells:
        for key, k in edge_counts(c).items():
            counts[key] = counts.get(key, 0) + k
    boundary = {e for e, c in counts.items() if c == 1}
    seed_edges = {
        (min(a, b), max(a, b))
        for loops in seeds.loops
        for ids in loops
        for a, b in zip(ids.tolist(), np.roll(ids, -1).tolist())
    }
    assert boundary == seed_edges
    assert np.all(cell_areas(points, quads) > 0)
    if route == "subdivision":
        assert info["all_quad"]


def test_bad_options_are_refused() -> None:
    domain = square_with_hole()
    with pytest.raises(OptionError, match="route"):
        gmsh_quad_mesh(domain, 0.1, route="paving")
    with pytest.raises(SizeError, match="size"):
        gmsh_quad_mesh(domain, -1.0)
    _, seeds = square_with_hole_seeds()
    with pytest.raises(OptionError, match="quasi"):
        gmsh_quad_mesh(domain, 0.1, route="quasi", seeds=seeds)
    odd = FakeSeeds(seeds.points, [[seeds.loops[0][0], seeds.loops[0][1][:-1]]], seeds.corner)
    with pytest.raises(OptionError, match="even"):
        gmsh_quad_mesh(domain, 0.1, route="subdivision", seeds=odd)


def two_region_seeds() -> tuple[Domain, FakeSeeds, int]:
    """Seeds of two_regions(): the 21 curve seeds first, shared by both loops."""
    domain, curve = two_regions()
    others = np.array(
        [
            # left: ids 21-25
            [0.0, 0.0],
            [0.25, 0.0],
            [0.25, 1.0],
            [0.0, 1.0],
            [0.0, 0.5],
            # right: ids 26-30
            [0.75, 0.0],
            [1.0, 0.0],
            [1.0, 0.5],
            [1.0, 1.0],
            [0.75, 1.0],
        ]
    )
    points = np.vstack([curve, others])
    c = np.arange(21)
    left = np.concatenate([[21, 22], c, [23, 24, 25]])
    right = np.concatenate([[0, 26, 27, 28, 29, 30], c[::-1][:-1]])
    corner = np.zeros(len(points), dtype=bool)
    corner[[0, 20, 21, 24, 27, 29]] = True
    return domain, FakeSeeds(points, [[left], [right]], corner), len(curve)


@pytest.mark.parametrize("route", ["recombine", "subdivision"])
def test_seeds_on_a_shared_curve_stay_conformal(route: str) -> None:
    domain, seeds, n_curve = two_region_seeds()
    points, quads, info = gmsh_quad_mesh(domain, 0.1, route=route, seeds=seeds)
    assert np.array_equal(points[: len(seeds.points)], seeds.points)
    cells = [quads] + ([info["triangle_cells"]] if info["triangles"] else [])
    counts: dict[tuple[int, int], int] = {}
    for c in cells:
        for key, k in edge_counts(c).items():
            counts[key] = counts.get(key, 0) + k
    for a in range(n_curve - 1):
        assert counts[(a, a + 1)] == 2  # each shared seed edge: one cell on each side
    boundary = [e for e, c in counts.items() if c == 1]
    length = sum(np.linalg.norm(points[a] - points[b]) for a, b in boundary)
    assert length == pytest.approx(4.0, rel=1e-12)


def test_an_open_gmsh_session_is_left_open() -> None:
    import gmsh

    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.model.add("mine")
        gmsh_quad_mesh(square_with_hole(), 0.1)
        assert gmsh.isInitialized() and gmsh.model.getCurrent() == "mine"
    finally:
        gmsh.finalize()
