"""Mesh validity checks (DESIGN.md "Invariants") on hand-made valid and broken meshes."""
from __future__ import annotations


import numpy as np
import pytest
import shapely

from quadfront import validate
from quadfront.domain import Domain, Region
from quadfront.errors import MeshingError


def grid(nx: int, ny: int, h: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """An nx-by-ny grid of h-sized counter-clockwise quads on [0, nx h] x [0, ny h]."""
    x, y = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0))
    pts = np.column_stack([x.ravel(), y.ravel()]) * h
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    v = (j * (nx + 1) + i).ravel()
    return pts, np.column_stack([v, v + 1, v + nx + 2, v + nx + 1])


def rect(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def domain(*exteriors: np.ndarray, holes: tuple[np.ndarray, ...] = ()) -> Domain:
    regions = [Region(exterior=np.asarray(e, dtype=float), holes=()) for e in exteriors]
    regions[0] = Region(exterior=regions[0].exterior, holes=holes)
    return Domain(regions=tuple(regions))


def reasons_with(reasons: list[str], text: str) -> list[str]:
    return [r for r in reasons if text in r]


def test_grid_is_valid() -> None:
    pts, quads = grid(2, 2)
    dom = domain(rect(0, 0, 2, 2))
    assert validate.check(pts, quads) == []
    assert validate.check(pts, quads, dom) == []
    assert validate.is_valid(pts, quads, dom)
    validate.assert_valid(pts, quads, dom)


def test_shapely_domain_and_hole() -> None:
    pts, quads = grid(3, 3)
    keep = np.array([q for q in range(9) if q != 4])           # drop the middle quad
    pts_used = pts
    hole = rect(1, 1, 2, 2)[::-1]                               # clockwise
    assert validate.check(pts_used, quads[keep], domain(rect(0, 0, 3, 3), holes=(hole,))) == []
    poly = shapely.Polygon(rect(0, 0, 3, 3), [hole])
    assert validate.check(pts_used, quads[keep], poly) == []
    # the hole must not be meshed
    reasons = validate.check(pts, quads, poly)
    assert reasons_with(reasons, "mesh area 9 differs from the domain area 8")


def test_clockwise_quad() -> None:
    pts = rect(0, 0, 1, 1)
    reasons = validate.check(pts, np.array([[0, 3, 2, 1]]))
    assert reasons == ["quad 0 is clockwise (or degenerate) near (0.5, 0.5)"]


def test_inverted_quad_in_grid() -> None:
    pts, quads = grid(2, 2)
    quads[1] = quads[1][::-1]
    reasons = validate.check(pts, quads, domain(rect(0, 0, 2, 2)))
    assert reasons[0] == "quad 1 is clockwise (or degenerate) near (1.5, 0.5)"
    assert reasons_with(reasons, "runs the same way in quads")


def test_nonconvex_quad() -> None:
    dart = np.array([[0, 0], [2, 0], [2, 2], [1, 0.5]])
    reasons = validate.check(dart, np.array([[0, 1, 2, 3]]))
    assert len(reasons) == 1
    assert reasons[0].startswith("quad 0 is not convex at (1, 0.5) (scaled Jacobian -")


def test_flat_and_nearly_flat_corners_are_not_convex() -> None:
    q = np.array([[0, 1, 2, 3]])
    flat = np.array([[0, 0], [1, 0], [2, 0], [0, 1.0]])
    assert validate.check(flat, q) == ["quad 0 is not convex at (1, 0) (scaled Jacobian 0)"]
    nearly = np.array([[0, 0], [1, 0], [2, 1e-12], [0, 1.0]])
    assert validate.check(nearly, q)[0].startswith("quad 0 is not convex at (1, 0)")
    assert validate.check(nearly, q, tol=1e-15) == []


def test_overlapping_pair() -> None:
    pts = np.vstack([rect(0, 0, 1, 1), rect(0.5, 0.5, 1.5, 1.5)])
    reasons = validate.check(pts, np.array([[0, 1, 2, 3], [4, 5, 6, 7]]))
    assert reasons_with(reasons, "vertex 2 at (1, 1) lies inside quad 1 (quads overlap)")
    assert reasons_with(reasons, "vertex 4 at (0.5, 0.5) lies inside quad 0 (quads overlap)")
    assert reasons_with(reasons, "cross at (1, 0.5) (quads overlap)")


def test_crossing_without_vertex_inside() -> None:
    # a plus sign: two long quads cross, neither has a vertex inside the other
    pts = np.vstack([rect(0, 1, 3, 2), rect(1, 0, 2, 3)])
    reasons = validate.check(pts, np.array([[0, 1, 2, 3], [4, 5, 6, 7]]))
    assert len(reasons_with(reasons, "cross at")) == 4
    assert not reasons_with(reasons, "inside")


def test_quad_on_top_of_grid() -> None:
    pts, quads = grid(3, 3)
    pts = np.vstack([pts, rect(1.2, 1.2, 1.8, 1.8)])
    quads = np.vstack([quads, [[16, 17, 18, 19]]])
    reasons = validate.check(pts, quads)
    assert reasons_with(reasons, "vertex 16 at (1.2, 1.2) lies inside quad 4 (quads overlap)")


def test_hanging_node() -> None:
    pts = np.array([[0, 0], [1, 0], [1, 2], [0, 2], [2, 0], [2, 1], [1, 1], [2, 2]], dtype=float)
    quads = np.array([[0, 1, 2, 3], [1, 4, 5, 6], [6, 5, 7, 2]])
    assert validate.check(pts, quads) == [
        "vertex 6 at (1, 1) hangs on edge 1-2 of quad 0 (non-conformal)"]
    # inside a domain the crack also shows as mesh boundary off the domain boundary
    reasons = validate.check(pts, quads, domain(rect(0, 0, 2, 2)))
    assert reasons[0] == "vertex 6 at (1, 1) hangs on edge 1-2 of quad 0 (non-conformal)"
    assert reasons_with(reasons, "boundary vertex 6 at (1, 1) is off the domain boundary")


def test_crack_of_coincident_vertices() -> None:
    pts = np.vstack([rect(0, 0, 1, 1), rect(1, 0, 2, 1)])          # (1, 0), (1, 1) twice
    reasons = validate.check(pts, np.array([[0, 1, 2, 3], [4, 5, 6, 7]]), domain(rect(0, 0, 2, 1)))
    assert reasons_with(reasons, "vertex 1 at (1, 0) coincides with vertex 4")
    assert reasons_with(reasons, "vertex 2 at (1, 1) coincides with vertex 7")


def test_edge_used_three_times() -> None:
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [2, 0], [2, 1], [1, 2], [0, 2]], dtype=float)
    quads = np.array([[0, 1, 2, 3], [1, 4, 5, 2], [1, 2, 6, 7]])
    reasons = validate.check(pts, quads)
    assert reasons_with(reasons, "edge 1-2 from (1, 0) to (1, 1) is used by 3 quads (0 and 1 and 2)")


def test_mesh_not_covering_domain() -> None:
    pts, quads = grid(2, 2)
    reasons = validate.check(pts, quads, domain(rect(0, 0, 3, 2)))
    assert reasons[0] == ("mesh area 4 differs from the domain area 6 "
                          "(relative difference 0.333)")
    assert reasons_with(reasons, "boundary vertex 5 at (2, 1) is off the domain boundary "
                                 "(distance 1)")
    assert reasons_with(reasons, "domain corner (3, 0) is not a mesh vertex")


def test_boundary_vertex_off_domain() -> None:
    pts, quads = grid(2, 2)
    pts[1] = [1.0, -0.1]
    reasons = validate.check(pts, quads, domain(rect(0, 0, 2, 2)))
    assert reasons_with(reasons, "boundary vertex 1 at (1, -0.1) is off the domain boundary "
                                 "(distance 0.1)")
    assert reasons_with(reasons, "boundary edge 0-1 runs 0.1 from the domain boundary")
    assert reasons_with(reasons, "domain boundary point (1, 0) is 0.0995 from the mesh boundary")


def test_boundary_edge_cutting_a_domain_corner() -> None:
    # the mesh skips a slightly turning domain vertex: vertices on the boundary, edge not
    dom = domain(np.array([[0, 0], [1, -0.05], [2, 0], [2, 2], [0, 2]]))
    pts, quads = grid(1, 1, h=2.0)
    reasons = validate.check(pts, quads, dom)
    # (the edge's tolerance: 0.05 x the longest boundary edge there, 2)
    assert reasons_with(reasons, "domain boundary point (1, -0.05) is 0.05 from the mesh "
                                 "boundary (tolerance 0.1)") == []
    reasons = validate.check(pts, quads, dom, boundary_tolerance="0.02h")
    assert reasons_with(reasons, "domain boundary point (1, -0.05) is 0.05 from the mesh "
                                 "boundary (tolerance 0.04)")
    assert reasons_with(reasons, "boundary edge 0-1 runs 0.0499 from the domain boundary")
    assert validate.check(pts, quads, dom, boundary_tolerance=0.06) == []
    assert reasons_with(validate.check(pts, quads, dom, boundary_tolerance=0.04),
                        "boundary edge 0-1 runs 0.0499 from the domain boundary (tolerance 0.04)")
    assert not reasons_with(reasons, "boundary vertex")
    assert not reasons_with(reasons, "corner")                   # turn < 30 degrees


def test_missing_corner() -> None:
    pts, quads = grid(2, 2)
    assert validate.check(pts, quads, corners=np.array([[1.0, 1.0], [2.0, 2.0]])) == []
    reasons = validate.check(pts, quads, corners=np.array([[0.5, 0.0], [1.0, 1.0]]))
    assert reasons == ["corner (0.5, 0) is not a mesh vertex"]
    # a domain vertex turning by 45 degrees must be a mesh vertex
    dom = domain(np.array([[0, 0], [1, -1], [2, 0], [2, 2], [0, 2]]))
    reasons = validate.check(pts, quads, dom)
    assert reasons_with(reasons, "domain corner (1, -1) is not a mesh vertex")


def test_turning_vertices() -> None:
    ring = np.array([[0, 0], [1, 0], [2, 0], [2, 2], [1, 2.2], [0, 2]])
    got = validate._turning_vertices(ring)
    assert got.tolist() == [[0, 0], [2, 0], [2, 2], [0, 2]]


def test_structure_errors() -> None:
    pts, quads = grid(1, 1)
    assert validate.check(pts, quads[:, :3]) == [
        "cells must be quads: expected an (m, 4) array, got shape (1, 3)"]
    assert validate.check(pts, np.array([[0, 1, 3, 9]])) == [
        "quad 0 refers to vertex 9, but there are 4 points"]
    assert validate.check(pts, np.array([[0, 1, 1, 3]])) == ["quad 0 repeats vertex 1"]
    assert validate.check(pts, quads.astype(float)) == [
        "quads must hold integer vertex ids, got dtype float64"]
    assert validate.check(pts[:, :1], quads)[0].startswith("points must be an (n, 2) array")
    bad = pts.copy()
    bad[2, 0] = np.nan
    assert validate.check(bad, quads) == ["point 2 is not finite: (nan, 1)"]
    assert validate.check(pts, np.zeros((0, 4), dtype=int)) == ["the mesh has no quads"]


def test_unused_vertex() -> None:
    pts, quads = grid(1, 1)
    pts = np.vstack([pts, [[5.0, 5.0]]])
    assert validate.check(pts, quads) == ["vertex 4 at (5, 5) is used by no quad"]


def test_many_failures_are_capped() -> None:
    pts, quads = grid(4, 4)
    reasons = validate.check(pts, quads[:, ::-1])
    cw = reasons_with(reasons, "is clockwise")
    assert len(cw) == validate._EXAMPLES
    assert "and 11 more clockwise quads" in reasons


def test_assert_valid_raises() -> None:
    pts, quads = grid(2, 2)
    quads[1] = quads[1][::-1]
    with pytest.raises(MeshingError, match=r"^invalid mesh: quad 1 is clockwise .* more\)$"):
        validate.assert_valid(pts, quads, limit=1)
    assert not validate.is_valid(pts, quads)


def test_two_regions_shared_curve() -> None:
    pts, quads = grid(2, 1)
    dom = domain(rect(0, 0, 1, 1), rect(1, 0, 2, 1))
    assert validate.check(pts, quads, dom) == []
    # the shared curve is not mesh boundary: a mesh of the left region alone is short
    reasons = validate.check(pts, quads[:1], dom)
    assert reasons_with(reasons, "mesh area 1 differs from the domain area 2")
    assert reasons_with(reasons, "boundary edge 1-4 runs 0.5 from the domain boundary")


@pytest.mark.parametrize(("scale", "offset"), [(1e-6, 0.0), (1.0, 1e7), (1e-6, 3.0), (1e4, -1e6)])
def test_scaled_and_offset_copies(scale: float, offset: float) -> None:
    rng = np.random.default_rng(3)
    pts, quads = grid(5, 4)
    inner = (pts[:, 0] % 5 != 0) & (pts[:, 1] % 4 != 0)
    pts[inner] += rng.uniform(-0.2, 0.2, (inner.sum(), 2))
    dom = domain(rect(0, 0, 5, 4))
    moved = pts * scale + offset
    dom_moved = domain(rect(0, 0, 5, 4) * scale + offset)
    assert validate.check(moved, quads, dom_moved) == []

    # and the same defects are found at every scale
    hang = np.array([[0, 0], [1, 0], [1, 2], [0, 2], [2, 0], [2, 1], [1, 1], [2, 2]], dtype=float)
    hq = np.array([[0, 1, 2, 3], [1, 4, 5, 6], [6, 5, 7, 2]])
    got = validate.check(hang * scale + offset, hq)
    assert len(got) == 1 and "vertex 6" in got[0] and "hangs on edge 1-2 of quad 0" in got[0]
    off = pts.copy()
    off[2] = [2.0, -0.01]
    got = validate.check(off * scale + offset, quads, domain(rect(0, 0, 5, 4) * scale + offset))
    assert reasons_with(got, "boundary vertex 2 at")
    assert len(got) == 1                   # 0.01 off: within the boundary tolerance (0.05h)
    assert validate.check(pts, quads, dom) == []


def test_random_renumbered_grid_is_valid() -> None:
    rng = np.random.default_rng(4)
    pts, quads = grid(20, 13)
    inner = (pts[:, 0] % 20 != 0) & (pts[:, 1] % 13 != 0)
    pts[inner] += rng.uniform(-0.3, 0.3, (inner.sum(), 2))
    perm = rng.permutation(len(pts))
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    shuffled = np.roll(inv[quads], 2, axis=1)[rng.permutation(len(quads))]
    assert validate.check(pts[perm], shuffled, domain(rect(0, 0, 20, 13))) == []


def test_large_mesh() -> None:
    """(its speed: `quadfront bench micro --only validate_200k`)"""
    rng = np.random.default_rng(5)
    pts, quads = grid(450, 450)                                     # 202,500 quads
    inner = (pts[:, 0] % 450 != 0) & (pts[:, 1] % 450 != 0)
    pts[inner] += rng.uniform(-0.2, 0.2, (inner.sum(), 2))
    assert validate.check(pts, quads, domain(rect(0, 0, 450, 450))) == []



def test_boundary_tolerance_accepts_chords_of_a_traced_zigzag_and_refuses_a_cut_notch():
    """A 10 x 1 strip of 0.1 quads. Its domain's top is traced with a vertex every 0.05, the
    ones between mesh vertices 0.012 above and below by turns (each turns the boundary by 27
    degrees, less than a corner's 30, and the area is unchanged): the mesh edges run 0.012
    from the trace, 0.12 x their length, beyond the default tolerance (0.05 x the local
    element size) and within a tolerance of 0.015 domain units or 0.15h. A 0.1-wide,
    0.05-deep notch that a mesh edge cuts across is refused at those tolerances."""
    pts, qs = grid(100, 10, 0.1)
    xs = np.linspace(10.0, 0.0, 201)
    k = np.arange(201)
    ys = 1.0 + np.where(k % 2 == 1, 0.012 * np.where(k % 4 == 1, 1.0, -1.0), 0.0)
    zigzag = Domain.from_rings(np.vstack([[0.0, 0.0], [10.0, 0.0], np.column_stack([xs, ys])]))
    assert any("runs 0.0117 from the domain boundary (tolerance 0.005)" in r
               for r in validate.check(pts, qs, zigzag))
    assert validate.check(pts, qs, zigzag, boundary_tolerance=0.015) == []
    assert validate.check(pts, qs, zigzag, boundary_tolerance="0.15h") == []
    assert validate.boundary_distance(pts, qs, zigzag) == pytest.approx(0.012, rel=1e-6)
    notch = Domain.from_rings(np.array([[0, 0], [10, 0], [10, 1], [5.1, 1], [5.1, 0.95],
                                        [5.0, 0.95], [5.0, 1], [0, 1]], dtype=float))
    for tol in (0.015, "0.15h"):
        cut = validate.check(pts, qs, notch, boundary_tolerance=tol)
        assert any("domain boundary point (5, 0.95) is 0.05 from the mesh boundary" in r
                   for r in cut)


def _box_pairs_reference(lo_a, hi_a, lo_b=None, hi_b=None):
    """Every intersecting pair by brute force, as a set."""
    self_join = lo_b is None
    lo_b, hi_b = (lo_a, hi_a) if self_join else (lo_b, hi_b)
    hit = ((lo_a[:, None, 0] <= hi_b[None, :, 0]) & (lo_b[None, :, 0] <= hi_a[:, None, 0])
           & (lo_a[:, None, 1] <= hi_b[None, :, 1]) & (lo_b[None, :, 1] <= hi_a[:, None, 1]))
    i, j = np.nonzero(np.triu(hit, 1) if self_join else hit)
    return set(zip(i.tolist(), j.tolist()))


@pytest.mark.parametrize("self_join", [True, False])
def test_box_pairs_in_chunks_are_the_pairs_of_one_expansion(self_join: bool) -> None:
    """The broad phase expands its candidate pairs a chunk at a time: any chunk size gives the
    same pairs in the same order, each intersecting pair once (against brute force), and
    ``each`` sees them chunk by chunk in that order."""
    from quadfront._boxes import box_pairs

    rng = np.random.default_rng(7)
    lo = rng.random((400, 2))
    hi = lo + rng.random((400, 2)) * rng.choice([0.002, 0.05, 0.2], (400, 1))
    other = () if self_join else (lo[:150] * 0.9 + 0.05, lo[:150] * 0.9 + 0.08)
    i, j = box_pairs(lo, hi, *other, chunk=1 << 30)
    assert set(zip(i.tolist(), j.tolist())) == _box_pairs_reference(lo, hi, *other)
    assert len(set(zip(i.tolist(), j.tolist()))) == len(i) > 100
    for chunk in (1, 5, 97):
        ci, cj = box_pairs(lo, hi, *other, chunk=chunk)
        assert np.array_equal(ci, i) and np.array_equal(cj, j)
        seen = box_pairs(lo, hi, *other, chunk=chunk, each=lambda a, b: (a, b))
        assert len(seen) > 1
        assert np.array_equal(np.concatenate([a for a, _ in seen]), i)
        assert np.array_equal(np.concatenate([b for _, b in seen]), j)


def test_reasons_do_not_depend_on_the_chunks(monkeypatch) -> None:
    """A grid with an inverted quad, a vertex pushed into its neighbour's quad and a crossing:
    the same reasons, in the same order, with chunks of a few pairs and quads as in one go."""
    from quadfront import _boxes, quality

    rng = np.random.default_rng(3)
    pts, quads = grid(30, 20)
    inner = (pts[:, 0] % 30 != 0) & (pts[:, 1] % 20 != 0)
    pts[inner] += rng.uniform(-0.25, 0.25, (inner.sum(), 2))
    pts[100] += (0.9, 0.0)
    pts[300] += (0.0, 1.6)
    quads[50] = quads[50, ::-1]
    dom = domain(rect(0, 0, 30, 20))
    whole = validate.check(pts, quads, dom)
    assert len(whole) > 5 and any("cross" in r for r in whole)
    assert any("inside quad" in r for r in whole)
    monkeypatch.setattr(_boxes, "PAIR_CHUNK", 7)
    monkeypatch.setattr(quality, "QUAD_CHUNK", 5)
    assert validate.check(pts, quads, dom) == whole
