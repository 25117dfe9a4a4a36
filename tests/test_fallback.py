"""Closures, splits and repairs (engine.closure, engine.splits, improve.repatch,
optimize) on small hand-made cases."""
from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import MultiPolygon, Polygon

import quadfront
from quadfront import topology
from quadfront.engine import closure, splits
from quadfront.improve import repatch
from quadfront.policy import get as get_policy
from quadfront.quality import per_quad_scaled_jacobian
from quadfront.validate import check

RULES = get_policy("rules").bind()


def _quads_of(points, loops, res):
    newp, q = res
    return np.vstack([points, newp]), q


def _assert_fills(points, loops, allp, q):
    """Valid, conformal, covers the polygon exactly, keeps every loop edge whole."""
    poly = Polygon(points[loops[0]], [points[lp] for lp in loops[1:]])
    assert check(allp, q, poly) == []
    edges = {}
    for quad in q:
        for k in range(4):
            a, b = int(quad[k]), int(quad[(k + 1) % 4])
            edges[(a, b)] = edges.get((a, b), 0) + 1
    for lp in loops:
        for a, b in zip(lp, np.roll(lp, -1)):
            assert edges.get((int(a), int(b)), 0) == 1, "a loop edge was split or lost"


def _sliver(n_short=12):
    """A thin strip: one long edge against ``n_short`` short ones, a sub-degree tip."""
    x = np.linspace(0.0, 1.0, n_short + 1)
    bottom = np.column_stack([x, 0.01 * np.sin(7 * x) * x])
    top = np.array([[1.02, 0.03]])
    return np.vstack([bottom, top])


def test_parity_split_fills_a_sliver_loop_with_its_edges_whole():
    pts = _sliver()
    loop = np.arange(len(pts))
    res = splits.parity_split(pts, [loop])
    assert res is not None
    allp, q = _quads_of(pts, [loop], res)
    _assert_fills(pts, [loop], allp, q)


@pytest.mark.parametrize("n", [4, 6, 10, 16])
def test_parity_split_of_even_polygons(n):
    rng = np.random.default_rng(n)
    t = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = rng.uniform(0.5, 1.0, n)
    pts = np.column_stack([r * np.cos(t), r * np.sin(t)])
    loop = np.arange(n)
    res = splits.parity_split(pts, [loop])
    assert res is not None
    allp, q = _quads_of(pts, [loop], res)
    _assert_fills(pts, [loop], allp, q)


def test_parity_split_with_a_hole():
    outer = np.array([(0, 0), (1, 0), (2, 0), (3, 0), (3, 3), (0, 3)], float)
    hole = np.array([(1, 1), (1, 2), (2, 2), (2, 1)], float)   # clockwise
    pts = np.vstack([outer, hole])
    loops = [np.arange(6), np.arange(6, 10)]
    res = splits.parity_split(pts, loops)
    assert res is not None
    allp, q = _quads_of(pts, loops, res)
    _assert_fills(pts, loops, allp, q)


def test_parity_split_refuses_an_odd_polygon():
    pts = np.array([(0, 0), (1, 0), (1, 1), (0.5, 1.5), (0, 1)], float)
    assert splits.parity_split(pts, [np.arange(5)]) is None


def test_local_split_closes_a_stuck_sliver_loop_without_touching_other_quads():
    pts = _sliver()
    loop = np.arange(len(pts))
    # an unrelated quad elsewhere must survive
    far = np.array([(5, 5), (6, 5), (6, 6), (5, 6)], float)
    allpts = np.vstack([pts, far])
    quads = np.array([[len(pts), len(pts) + 1, len(pts) + 2, len(pts) + 3]])
    res = splits.local_split(allpts, quads, loop)
    assert res is not None
    newp, q, keep, used = res
    assert keep.tolist() == [True] and used == []
    domain = MultiPolygon([Polygon(pts), Polygon(far)])
    assert check(np.vstack([allpts, newp]), np.vstack([quads[keep], q]), domain) == []


def _flat_boundary_pair():
    """Two quads: T closes the boundary vertex 1 (turn of 3.4 degrees) alone, N beside it."""
    pts = np.array([(0, 0), (1, -0.03), (2, 0), (3, 0), (3, 1), (1, 1)], float)
    quads = np.array([[0, 1, 2, 5], [2, 3, 4, 5]])
    return pts, quads


def test_ladder_gives_the_flat_boundary_vertex_a_second_quad():
    pts, quads = _flat_boundary_pair()
    assert per_quad_scaled_jacobian(pts, quads).min() < 0.1
    newp, q, w = closure._ladder_split(pts, np.array([1, 2, 3, 4, 5, 0]))
    allp = np.vstack([pts, newp])
    assert w >= 0.3
    assert check(allp, q, Polygon(pts)) == []
    assert (q == 1).any(axis=1).sum() == 2


def test_improve_worst_removes_a_triangle_like_boundary_quad():
    pts, quads = _flat_boundary_pair()
    fixed = np.ones(len(pts), bool)
    region = np.zeros(len(quads), np.int32)
    p2, q2, r2, done = repatch.improve_worst(pts, quads, region, fixed, RULES)
    assert done >= 1 and len(r2) == len(q2)
    assert check(p2, q2, Polygon(pts)) == []
    assert per_quad_scaled_jacobian(p2, q2).min() >= 0.3
    assert (q2 == 1).any(axis=1).sum() >= 2


def test_untangle_points_makes_a_folded_star_convex():
    # a centre vertex pushed outside its star of four quads
    pts = np.array([(0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (1, 2), (0, 2), (0, 1),
                    (2.6, 1.7)], float)
    quads = np.array([[0, 1, 8, 7], [1, 2, 3, 8], [8, 3, 4, 5], [7, 8, 5, 6]])
    assert per_quad_scaled_jacobian(pts, quads).min() < 0
    out = splits.untangle_points(pts, quads, np.array([8]))
    assert np.array_equal(out[:8], pts[:8])
    assert per_quad_scaled_jacobian(out, quads).min() > 0.9


def test_paper_polygon_is_closed_locally():
    """A random polygon of the paper's kind whose engine run gets stuck in a sliver: the
    stuck loop is closed by a local last resort, never by re-meshing the whole region."""
    from quadfront.learn.data import make_domain

    dom, size = make_domain("paper", 99, 0)
    m = quadfront.mesh(dom, size)
    fb = m.report()["fallbacks"]
    assert "region_split" not in fb
    assert m.report()["sj_mean"] > 0.6


def test_repatch_never_re_advances_a_long_hole(monkeypatch):
    # a 1 x 40 strip of quads: its hole has 82 edges, more than REPATCH_MAX_LOOP
    n = 40
    x = np.arange(n + 1, dtype=float)
    pts = np.vstack([np.c_[x, np.zeros(n + 1)], np.c_[x, np.ones(n + 1)]])
    quads = np.array([[i, i + 1, n + 2 + i, n + 1 + i] for i in range(n)], np.int64)
    fixed = np.zeros(len(pts), bool)
    calls = []

    def advance_patch(*a):
        calls.append(a)
        raise AssertionError("re-advanced a hole longer than the cap")

    monkeypatch.setattr(repatch, "advance_patch", advance_patch)
    assert 2 * n + 2 > repatch.REPATCH_MAX_LOOP
    assert repatch._repatch(pts, quads, np.arange(n), fixed, len(pts), RULES) is None
    assert not calls


def test_untangle_points_visits_only_what_changed():
    # a valid regular grid: the first sweep moves nothing, so it stops after one sweep
    g = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0)), -1).reshape(-1, 2)
    quads = np.array([[r * 5 + c, r * 5 + c + 1, r * 5 + c + 6, r * 5 + c + 5]
                      for r in range(4) for c in range(4)], np.int64)
    out = splits.untangle_points(g, quads, np.array([6, 7, 8, 11, 12, 13, 16, 17, 18]))
    assert np.allclose(out, g)


def test_the_paper_knee_under_rules_has_no_quad_below_0_3():
    """The rules policy on the paper's knee left a near-degenerate quad (0.22) before the seeds
    were graded across rings and the hard re-mesh of improve_worst saved it; the hard re-mesh
    is gone (graded seeds leave no such quad on the paper, held-out or training-style
    domains), and the knee's worst quad is above 0.3 without it."""
    from quadfront.bench.paper import paper_domain
    from quadfront.meshing import mesh

    case = paper_domain("knee").case()
    m = mesh(case.domain, case.size, policy="rules")
    assert not m.validate()
    assert m.quality()["sj_worst"] >= 0.3


def test_improve_worst_by_squareness_re_advances_a_flat_strip():
    """A flat strip along the boundary (two interior vertices pulled to 0.02 above it): every
    corner is near 90 degrees, so the scaled-Jacobian key leaves it (0.71); the R^s key
    (0.15) re-advances its patch."""
    from shapely.geometry import box

    from quadfront.quality import per_quad_rs

    n = 5
    g = np.stack(np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float)), -1)
    pts = g.reshape(-1, 2)
    quads = np.array([[r * n + c, r * n + c + 1, (r + 1) * n + c + 1, (r + 1) * n + c]
                      for r in range(n - 1) for c in range(n - 1)], np.int64)
    pts[[n + 1, n + 2], 1] = 0.02
    x, y = pts[:, 0], pts[:, 1]
    fixed = (x == 0) | (x == n - 1) | (y == 0) | (y == n - 1)
    region = np.zeros(len(quads), np.int32)
    assert per_quad_scaled_jacobian(pts, quads).min() > 0.7
    assert per_quad_rs(pts, quads).min() < 0.2
    assert repatch.improve_worst(pts, quads, region, fixed, RULES)[3] == 0
    p2, q2, r2, done = repatch.improve_worst(pts, quads, region, fixed, RULES, key="rs")
    assert done == 1 and len(r2) == len(q2)
    used = np.unique(q2)
    assert check(p2[used], np.searchsorted(used, q2), box(0, 0, n - 1, n - 1)) == []
    assert per_quad_rs(p2, q2).min() >= 0.3
    assert per_quad_scaled_jacobian(p2, q2).min() >= 0.3


def _grid_ring():
    """A 4 x 4 lattice (ids 4 j + i) and its eight quads around the centre cell."""
    pts = np.array([(i, j) for j in range(4) for i in range(4)], float)
    quads = np.array([[4 * j + i, 4 * j + i + 1, 4 * j + i + 5, 4 * j + i + 4]
                      for j in range(3) for i in range(3) if (i, j) != (1, 1)])
    boundary = np.ones(16, np.int64)
    boundary[[5, 6, 9, 10]] = 0
    return pts, quads, boundary


def test_untangle_close_closes_a_dart_by_its_own_quad():
    # the centre cell's corner 10 pulled in past the diagonal: the loop (5, 6, 10, 9) is a
    # dart (a corner beyond 180 degrees); its ring of quads is still convex
    pts, quads, boundary = _grid_ring()
    pts[10] = (1.35, 1.35)
    loop = np.array([5, 6, 10, 9])
    assert per_quad_scaled_jacobian(pts, quads).min() > 0
    assert per_quad_scaled_jacobian(pts, loop[None]).min() < 0
    out = closure.untangle_close(pts, quads, boundary, loop)
    assert out is not None
    p2, q2, w = out
    assert len(q2) == 9 and w > 0.5
    assert np.array_equal(p2[boundary == 1], pts[boundary == 1])
    assert check(p2, q2, Polygon([(0, 0), (3, 0), (3, 3), (0, 3)])) == []


def test_untangle_close_drops_the_vertex_a_single_quad_would_leave_a_doublet():
    # vertex 16 inside the centre cell with one quad (16, 9, 5, 6): closing the loop
    # (16, 6, 10, 9) by its quad would give 16 two quads; the pair becomes the centre cell
    pts, quads, boundary = _grid_ring()
    pts = np.vstack([pts, [(1.6, 1.6)]])
    boundary = np.append(boundary, 0)
    quads = np.vstack([quads, [16, 9, 5, 6]])
    loop = np.array([16, 6, 10, 9])
    assert per_quad_scaled_jacobian(pts, quads).min() > 0
    out = closure.untangle_close(pts, quads, boundary, loop)
    assert out is not None
    p2, q2, w = out
    assert len(q2) == 9 and not (q2 == 16).any() and w > 0.9
    assert check(p2[:16], q2, Polygon([(0, 0), (3, 0), (3, 3), (0, 3)])) == []


def test_untangle_close_leaves_a_dart_it_cannot_fix():
    # every vertex of the dart on the boundary (fixed): nothing may move, so no quad
    pts, quads, boundary = _grid_ring()
    pts[10] = (1.35, 1.35)
    boundary[:] = 1
    assert closure.untangle_close(pts, quads, boundary, np.array([5, 6, 10, 9])) is None


def test_cheap_close_remaining_closes_a_dart_and_refuses_what_needs_a_last_resort():
    from quadfront.errors import MeshingError

    # the dart of the grid ring: closed by its own quad, as the engine's leftovers are
    pts, quads, boundary = _grid_ring()
    pts[10] = (1.35, 1.35)
    counts: dict = {}
    p2, q2, _ = closure.close_remaining(pts, quads, [np.array([5, 6, 10, 9])], boundary,
                                         1.0, counts, policy=None, cheap=True)
    assert counts == {"untangle_close": 1}
    assert check(p2, q2, Polygon([(0, 0), (3, 0), (3, 3), (0, 3)])) == []
    # a 3 x 1 hole (eight edges) in a 5 x 3 block of cells: no hexagon, no own quad, so
    # only a re-advance or a split could close it, which the cheap mode never tries
    # (a re-advance would raise: the cheap mode never calls one)
    pts = np.array([(i, j) for j in range(4) for i in range(6)], float)
    quads = np.array([[6 * j + i, 6 * j + i + 1, 6 * j + i + 7, 6 * j + i + 6]
                      for j in range(3) for i in range(5) if not (j == 1 and 1 <= i <= 3)])
    hole = np.array([7, 8, 9, 10, 16, 15, 14, 13])
    with pytest.raises(MeshingError):
        closure.close_remaining(pts, quads, [hole], np.ones(24, np.int64), 1.0, {},
                                policy=None, cheap=True)


def test_window_holds_the_quads_within_the_rings():
    # a 6 x 6 grid of cells; vertex (3, 3) (id 24) has 4 quads, 16 within two rings, and
    # every one of the 36 within three (the rings stop at the grid's edge)
    n = 7
    quads = np.array([[j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i]
                      for j in range(n - 1) for i in range(n - 1)], np.int64)
    for rings, cells in ((1, 4), (2, 16), (3, 36)):
        win = topology.quads_within(quads, [24], rings)
        assert len(win) == cells and np.all(np.diff(win) > 0)
        lo, hi = 3 - rings, 3 + rings   # cell (i, j) is row j * 6 + i
        assert {int(r) for r in win} == {j * 6 + i for j in range(max(lo, 0), min(hi, 6))
                                         for i in range(max(lo, 0), min(hi, 6))}


def test_wraps_once_tells_a_star_from_a_folded_one():
    from quadfront.geometry import wraps_once

    # the centre vertex 4 of a 3 x 3 lattice: its four quads turn once around it
    pts = np.array([(i, j) for j in range(3) for i in range(3)], float)
    star = [[4, 5, 8, 7], [4, 7, 6, 3], [4, 3, 0, 1], [4, 1, 2, 5]]
    assert wraps_once(pts, star, 4)
    assert wraps_once(pts, np.array(star), 4)
    # three of them cover three quarters of a turn only (vertex 4 on the hole's edge)
    assert not wraps_once(pts, star[:3], 4)
    # a folded star: vertex 4 pushed past its neighbours, the corners sum to no full turn
    folded = pts.copy()
    folded[4] = (2.5, 2.5)
    assert not wraps_once(folded, star, 4)


def test_hole_bounds_cap_is_the_sharpest_hole_corner() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [2.0, 0.0], [2.0, 1.0]])
    quads = np.array([[0, 1, 2, 3], [1, 4, 5, 2]], np.int64)
    acc = np.zeros(len(pts))
    assert repatch.hole_bounds(pts, quads, np.array([0, 1]), acc) == (1.0, 1.0)  # right angles
    # a quad with a 10-degree corner at vertex 0 (its other corners 45 to 153 degrees)
    a = np.radians(10.0)
    pts2 = np.array([[0.0, 0.0], [1.0, 0.0], [1.2, 0.1], [np.cos(a), np.sin(a)]])
    q2 = np.array([[0, 1, 2, 3]], np.int64)
    sj_cap, rs_cap = repatch.hole_bounds(pts2, q2, np.array([0]), np.zeros(4))
    assert sj_cap == pytest.approx(np.sin(np.radians(10.0)), rel=1e-12)
    assert rs_cap == pytest.approx((10.0 / 90.0) ** (1 / 3), rel=1e-12)
    assert not acc.any()   # the scratch is left zero
    # a corner that is not convex: no bound
    bad = np.array([[0, 3, 2, 1]], np.int64)
    assert repatch.hole_bounds(pts, bad, np.array([0]), np.zeros(len(pts))) == (1.0, 1.0)


def test_no_remesh_of_a_patch_beats_its_hole_bounds() -> None:
    """Every candidate ``improve_worst`` would re-advance around the sharp corner of a thin
    triangle stays under the cap that lets it skip them."""
    m = quadfront.mesh([(0, 0), (1, 0), (1, np.tan(np.radians(8.0)))], size=0.01,
                       validate=False)
    pts = m.points / np.abs(m.points).max()
    quads = np.asarray(m.quads, np.int64)
    fixed = np.zeros(len(pts), bool)
    fixed[topology.boundary_vertex_mask(quads, len(pts))] = True
    acc = np.zeros(len(pts))
    tried = 0
    for rings in (1, 2, 3):
        patch = topology.quads_within(quads, [0], rings)
        cand = repatch._repatch(pts, quads, patch, fixed, len(pts), RULES, relaxed=True)
        sj_cap, _ = repatch.hole_bounds(pts, quads, patch, acc)
        assert sj_cap < 0.2      # the 8-degree corner is on every such hole
        if cand is not None:
            tried += 1
            assert cand[2] <= sj_cap + 1e-12
    assert tried


def test_leftover_grid_grows_with_the_hole() -> None:
    assert closure.leftover_cells([np.arange(8)]) == 200
    assert closure.leftover_cells([np.arange(100), np.arange(20)]) == 480
    assert closure.leftover_cells([np.arange(1000)]) == 1500
