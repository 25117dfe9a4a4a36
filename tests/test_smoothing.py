"""Quality-guarded smoothing: invariants on seeded random meshes, kernel against reference."""

from __future__ import annotations


import numpy as np
import pytest

from quadfront.smoothing import (
    scaled_jacobian_min as _scaled_jacobian_min,
    _smooth_reference,
    smooth,
)
from quadfront.topology import boundary_vertex_mask


def grid(nx: int, ny: int, sx: float = 1.0, sy: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Structured (nx x ny)-cell grid of the box [0, sx] x [0, sy], counter-clockwise quads."""
    x, y = np.meshgrid(np.linspace(0.0, sx, nx + 1), np.linspace(0.0, sy, ny + 1))
    points = np.stack([x.ravel(), y.ravel()], axis=1)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1)
    return points, quads.reshape(-1, 4)


def triangle_split(points: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every counter-clockwise triangle into three quads (valence-3 centre, many EPs)."""
    pts = [tuple(p) for p in points]
    mids: dict[tuple[int, int], int] = {}

    def mid(u: int, w: int) -> int:
        key = (min(u, w), max(u, w))
        if key not in mids:
            mids[key] = len(pts)
            pts.append(tuple((points[u] + points[w]) / 2))
        return mids[key]

    quads = []
    for a, b, c in tris:
        mab, mbc, mca = mid(a, b), mid(b, c), mid(c, a)
        g = len(pts)
        pts.append(tuple((points[a] + points[b] + points[c]) / 3))
        quads += [(a, mab, g, mca), (b, mbc, g, mab), (c, mca, g, mbc)]
    return np.array(pts), np.array(quads)


def random_split_mesh(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit square: n x n cells, each cut along a random diagonal, triangles split into quads."""
    rng = np.random.default_rng(seed)
    points, cells = grid(n, n)
    tris = []
    for a, b, c, d in cells:
        tris += [(a, b, c), (a, c, d)] if rng.random() < 0.5 else [(a, b, d), (b, c, d)]
    return triangle_split(points, np.array(tris))


def jiggle(points: np.ndarray, quads: np.ndarray, amp: float, seed: int) -> np.ndarray:
    """Move interior vertices by up to ``amp`` times the mean edge length, keeping quads convex."""
    rng = np.random.default_rng(seed)
    inner = ~boundary_vertex_mask(quads, len(points))
    edges = points[np.roll(quads, -1, axis=1)] - points[quads]
    h = np.sqrt((edges**2).sum(-1)).mean()
    for _ in range(100):
        out = points.copy()
        out[inner] += rng.uniform(-amp, amp, (int(inner.sum()), 2)) * h
        if _scaled_jacobian_min(out, quads).min() > 0.0:
            return out
    raise RuntimeError("could not jiggle without inverting a quad")


def shape_min(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Per quad, the smoothing's quality q: min over corners of 2 cross(e, f) / (|e|^2 + |f|^2)."""
    p = points[quads]
    e = np.roll(p, -1, axis=1) - p
    e_in = np.roll(e, 1, axis=1)
    det = e_in[..., 0] * e[..., 1] - e_in[..., 1] * e[..., 0]
    return (2.0 * det / ((e_in**2).sum(-1) + (e**2).sum(-1))).min(axis=1)


def single_triangle() -> tuple[np.ndarray, np.ndarray]:
    """An equilateral triangle split into three quads around a valence-3 centre (vertex 6)."""
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(3.0) / 2]])
    return triangle_split(corners, np.array([[0, 1, 2]]))


def jiggled_grid(seed: int) -> tuple[np.ndarray, np.ndarray]:
    points, quads = grid(9, 7)
    return jiggle(points, quads, 0.35, seed), quads


def jiggled_stretched_grid(seed: int) -> tuple[np.ndarray, np.ndarray]:
    points, quads = grid(6, 10, 4.0, 1.0)
    return jiggle(points, quads, 0.2, seed), quads


def jiggled_split_mesh(seed: int) -> tuple[np.ndarray, np.ndarray]:
    points, quads = random_split_mesh(5, seed)
    return jiggle(points, quads, 0.15, seed), quads


MESHES = {"grid": jiggled_grid, "stretched": jiggled_stretched_grid, "split": jiggled_split_mesh}


@pytest.mark.parametrize("name", sorted(MESHES))
@pytest.mark.parametrize("seed", range(4))
def test_kernel_matches_reference(name: str, seed: int) -> None:
    points, quads = MESHES[name](seed)
    fixed = boundary_vertex_mask(quads, len(points))
    fixed[np.random.default_rng(seed).choice(len(points), 3, replace=False)] = True
    fast = smooth(points, quads, fixed)
    slow = _smooth_reference(points, quads, fixed)
    assert np.abs(fast - slow).max() <= 1e-12
    assert np.abs(fast - points).max() > 1e-3  # the comparison is not vacuous


@pytest.mark.parametrize("seed", range(6))
def test_perturbed_grid_gets_better(seed: int) -> None:
    points, quads = grid(12, 12)
    start = jiggle(points, quads, 0.35, seed)
    out = smooth(start, quads, boundary_vertex_mask(quads, len(points)))
    sj0, sj1 = _scaled_jacobian_min(start, quads), _scaled_jacobian_min(out, quads)
    assert sj1.min() > sj0.min() + 0.1
    assert sj1.min() > 0.9
    assert sj1.mean() > sj0.mean()
    assert shape_min(out, quads).min() >= shape_min(start, quads).min()


@pytest.mark.parametrize("name", sorted(MESHES))
@pytest.mark.parametrize("seed", range(5))
def test_quality_never_drops_and_nothing_inverts(name: str, seed: int) -> None:
    points, quads = MESHES[name](seed + 10)
    worst_sj, worst_q = _scaled_jacobian_min(points, quads).min(), shape_min(points, quads).min()
    for iterations in (1, 2, 4, 10):
        out = smooth(points, quads, iterations=iterations)
        sj, q = _scaled_jacobian_min(out, quads).min(), shape_min(out, quads).min()
        assert sj > 0.0
        assert sj >= worst_sj and q >= worst_q
        worst_sj, worst_q = sj, q


@pytest.mark.parametrize("seed", range(5))
def test_bad_quads_are_never_created(seed: int) -> None:
    """Inputs with inverted quads: a quad that is not strictly convex afterwards is untouched."""
    rng = np.random.default_rng(seed)
    points, quads = random_split_mesh(5, seed)
    inner = np.flatnonzero(~boundary_vertex_mask(quads, len(points)))
    start = points.copy()
    start[inner] += rng.normal(0.0, 0.04, (len(inner), 2))
    bad_before = _scaled_jacobian_min(start, quads) <= 0.0
    assert bad_before.any()
    out = smooth(start, quads)
    bad_after = _scaled_jacobian_min(out, quads) <= 0.0
    assert bad_after.sum() < bad_before.sum()
    assert not (bad_after & ~bad_before).any()
    assert np.array_equal(out[quads[bad_after]], start[quads[bad_after]])


@pytest.mark.parametrize("seed", range(3))
def test_fixed_vertices_bit_identical(seed: int) -> None:
    points, quads = MESHES["split"](seed)
    points = points * 3.7 + 0.1  # values that are not exactly representable round numbers
    fixed = boundary_vertex_mask(quads, len(points))
    fixed[np.random.default_rng(seed).choice(len(points), 5, replace=False)] = True
    out = smooth(points, quads, fixed)
    assert out is not points
    assert out[fixed].tobytes() == points[fixed].tobytes()
    assert not np.allclose(out[~fixed], points[~fixed])


def test_boundary_never_moves_without_mask() -> None:
    points, quads = MESHES["grid"](0)
    boundary = boundary_vertex_mask(quads, len(points))
    out = smooth(points, quads, fixed=None)
    assert out[boundary].tobytes() == points[boundary].tobytes()
    assert not np.allclose(out[~boundary], points[~boundary])


def test_hole_rim_never_moves() -> None:
    """Grid with a missing quad: the rim of the hole is boundary, found from the quads alone."""
    points, quads = grid(8, 8)
    quads = np.delete(quads, 3 * 8 + 3, axis=0)
    start = jiggle(points, quads, 0.3, 0)
    copy = start.copy()
    out = smooth(start, quads)
    assert start.tobytes() == copy.tobytes()  # the input is not modified
    rim = boundary_vertex_mask(quads, len(points))
    assert rim.sum() == 4 * 8 + 4
    assert out[rim].tobytes() == start[rim].tobytes()
    assert np.abs(out - _smooth_reference(start, quads)).max() <= 1e-12


def test_boundary_vertex_mask_of_a_grid() -> None:
    points, quads = grid(4, 3)
    mask = boundary_vertex_mask(quads, len(points))
    on_box = (points[:, 0] % 1.0 == 0.0) | (points[:, 1] % 1.0 == 0.0)
    assert np.array_equal(mask, on_box)
    assert mask.sum() == 2 * (4 + 3)


@pytest.mark.parametrize("offset", [(0.3, 0.1), (1.3, 1.3), (2.0, 0.0)])
def test_single_badly_placed_vertex_is_fixed(offset: tuple[float, float]) -> None:
    """One interior vertex pushed within (or beyond) its star goes back near its grid place."""
    points, quads = grid(6, 6)
    h = 1.0 / 6
    v = 3 * 7 + 3
    start = points.copy()
    start[v] += np.array(offset) * h
    out = smooth(start, quads)
    assert np.hypot(*(out[v] - points[v])) < 0.02 * h
    assert _scaled_jacobian_min(out, quads).min() > 0.99


def test_valence_three_centre_is_recentred() -> None:
    points, quads = single_triangle()
    start = points.copy()
    start[6] += (0.09, -0.06)  # off-centre, towards the bottom right
    assert _scaled_jacobian_min(start, quads).min() > 0.0
    out = smooth(start, quads)
    assert out[:6].tobytes() == start[:6].tobytes()
    assert np.hypot(*(out[6] - points[6])) < 1e-3
    assert _scaled_jacobian_min(out, quads).min() > np.sqrt(3.0) / 2 - 1e-3
    assert np.abs(out - _smooth_reference(start, quads)).max() <= 1e-12


def test_perfect_meshes_stay_put() -> None:
    """A square grid, a stretched grid (a local optimum of q) and the centred split triangle."""
    for points, quads in (grid(5, 5), grid(4, 8, 8.0, 1.0), single_triangle()):
        assert np.abs(smooth(points, quads) - points).max() <= 1e-12


@pytest.mark.parametrize("seed", range(3))
def test_tiny_and_offset_meshes_behave_the_same(seed: int) -> None:
    points, quads = MESHES["split"](seed)
    base = smooth(points, quads)
    assert np.abs(base - points).max() > 1e-3
    h = 0.1
    for scale, shift in ((1e-6, 0.0), (1.0, 1e7), (1e-6, 1e7 * 1e-6), (1e4, -3e9)):
        moved = points * scale + shift
        out = (smooth(moved, quads) - shift) / scale
        assert np.abs(out - base).max() <= 1e-6 * h, (scale, shift)
        assert _scaled_jacobian_min(out, quads).min() > 0.0


def test_iterations_and_empty_input() -> None:
    points, quads = MESHES["grid"](0)
    assert np.array_equal(smooth(points, quads, iterations=0), points)
    empty = smooth(points, np.zeros((0, 4), dtype=np.int64))
    assert np.array_equal(empty, points)
    lonely = np.vstack([points, [[5.0, 5.0]]])
    assert np.array_equal(smooth(lonely, quads)[-1], [5.0, 5.0])


@pytest.mark.parametrize(
    ("points", "quads", "fixed", "match"),
    [
        (np.zeros((4, 3)), np.array([[0, 1, 2, 3]]), None, r"points must have shape \(n, 2\)"),
        (np.zeros((4, 2)), np.array([[0, 1, 2]]), None, r"quads must have shape \(m, 4\)"),
        (np.zeros((4, 2)), np.array([[0, 1, 2, 4]]), None, "outside 0..3"),
        (np.zeros((4, 2)), np.array([[0, 1, 2, 3]]), np.zeros(3, bool), r"fixed must have shape"),
    ],
)
def test_bad_arguments(
    points: np.ndarray, quads: np.ndarray, fixed: np.ndarray | None, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        smooth(points, quads, fixed)


def test_a_100k_quad_grid_is_smoothed() -> None:
    """A jiggled 316 x 316 grid (~100k quads; its speed: `quadfront bench micro --only
    smooth_100k`)."""
    points, quads = grid(316, 316)
    start = jiggle(points, quads, 0.2, 0)
    out = smooth(start, quads)
    assert _scaled_jacobian_min(start, quads).min() < 0.9
    assert _scaled_jacobian_min(out, quads).min() > 0.9


def test_kernel_floor_matches_numpy() -> None:
    from quadfront.smoothing import _worst_jacobian

    for seed in range(3):
        points, quads = random_split_mesh(4, seed)
        points = points + np.random.default_rng(seed).normal(0.0, 0.05, points.shape)
        expected = _scaled_jacobian_min(points, quads).min()
        assert abs(_worst_jacobian(points, quads.ravel()) - expected) <= 1e-15


# ---------------------------------------------------------------- optimize_worst


def sliver_of_meeting_fronts() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 3 x 2 box whose middle row is one long edge against a sliver quad (angles about
    3/177/177/3 degrees) with two interior valence-3 vertices, as where two fronts met.
    Returns (points, quads, fixed): only the two sliver vertices may move."""
    points = np.array([(0, 0), (3, 0), (2, 0.05), (1, 0.05), (1, 1), (2, 1), (3, 1), (0, 1),
                       (0, -1), (3, -1)], float)
    quads = np.array([[0, 1, 2, 3], [0, 3, 4, 7], [3, 2, 5, 4], [2, 1, 6, 5], [8, 9, 1, 0]])
    fixed = np.ones(len(points), bool)
    fixed[[2, 3]] = False
    return points, quads, fixed


def test_optimize_worst_raises_a_sliver_the_smoother_keeps() -> None:
    from shapely.geometry import Polygon

    from quadfront.optimize import optimize_worst
    from quadfront.validate import check

    points, quads, fixed = sliver_of_meeting_fronts()
    assert _scaled_jacobian_min(points, quads).min() < 0.06
    # the quality-guarded smoother cannot leave this local optimum of its shape key
    assert _scaled_jacobian_min(smooth(points, quads, fixed), quads).min() < 0.1
    out, _ = optimize_worst(points, quads, fixed, threshold=0.3)
    # the worst at least doubles (0.05 -> 0.13), without stretching any quad beyond the cap
    # (uncapped, the search reached 0.3 only by pulling the sliver into a very long quad)
    from quadfront.quality import per_quad_aspect_ratio
    from quadfront.optimize import _OPT_ASPECT

    assert _scaled_jacobian_min(out, quads).min() >= 2 * _scaled_jacobian_min(points, quads).min()
    assert per_quad_aspect_ratio(out, quads).max() <= max(
        _OPT_ASPECT, per_quad_aspect_ratio(points, quads).max()) + 1e-9
    assert np.array_equal(out[fixed], points[fixed])
    assert check(out, quads, Polygon([(0, -1), (3, -1), (3, 1), (0, 1)])) == []


def test_optimize_worst_is_scale_and_offset_invariant() -> None:
    from quadfront.optimize import optimize_worst

    points, quads, fixed = sliver_of_meeting_fronts()
    ref, _ = optimize_worst(points, quads, fixed, threshold=0.3)
    # a power-of-two scale changes no rounding: the same moves exactly
    s = 2.0**-17
    out, _ = optimize_worst(points * s, quads, fixed, threshold=0.3)
    assert np.array_equal(out / s, ref)
    # other scales and far offsets round differently, so the search may take another path,
    # but it gets as far
    best = _scaled_jacobian_min(ref, quads).min()
    assert best >= 2 * _scaled_jacobian_min(points, quads).min()
    for scale, shift in ((1e-5, 0.0), (1e3, 1e4), (1.0, -3e5)):
        out, _ = optimize_worst(points * scale + shift, quads, fixed, threshold=0.3)
        assert np.array_equal(out[fixed], points[fixed] * scale + shift)
        assert _scaled_jacobian_min(out, quads).min() >= best - 0.02


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_optimize_worst_never_lowers_the_worst_nor_moves_the_boundary(seed: int) -> None:
    from quadfront.optimize import optimize_worst

    points, quads = random_split_mesh(5, seed)
    points = jiggle(points, quads, 0.1, seed)
    before = _scaled_jacobian_min(points, quads)
    out, raised = optimize_worst(points, quads, None, threshold=0.5)
    after = _scaled_jacobian_min(out, quads)
    assert after.min() >= before.min()
    assert raised > 0
    assert raised == int(((before < 0.5) & (after >= 0.5)).sum())
    rim = boundary_vertex_mask(quads, len(points))
    assert np.array_equal(out[rim], points[rim])


def test_optimize_worst_leaves_a_quad_fixed_corners_bound() -> None:
    from quadfront.optimize import optimize_worst

    # a 10-degree wedge corner in one quad whose three corner vertices are fixed
    t = np.radians(10.0)
    points = np.array([(0, 0), (2, 0), (1.2, 0.6), (2 * np.cos(t), 2 * np.sin(t))], float)
    quads = np.array([[0, 1, 2, 3]])
    fixed = np.array([True, True, False, True])
    from quadfront.optimize import fixed_corner_bound as _fixed_corner_bound

    bound = _fixed_corner_bound(points, quads, ~fixed)
    assert bound[0] == pytest.approx(np.sin(t))
    out, raised = optimize_worst(points, quads, fixed)
    assert raised == 0 and np.array_equal(out, points)


def test_mesh_raises_the_sliver_where_two_fronts_met() -> None:
    """The held-out case whose sliver no patch re-advance fixed: worst >= 0.3 after meshing."""
    from quadfront.bench.suites import heldout
    from quadfront.meshing import mesh

    (case,) = heldout(names=["rect_2_sines"])
    # the rules policy leaves the sliver; without the EP clean-up (which happens to remove it),
    # improve_worst's re-mesh or optimize_worst raises it
    m = mesh(case.domain, case.size, policy="rules", cleanup=False)
    assert m.quality()["sj_worst"] >= 0.3
    fb = m.info["fallbacks"]
    assert fb.get("worst_optimized", 0) + fb.get("quality_repatch", 0) >= 1
    assert mesh(case.domain, case.size, policy="rules").quality()["sj_worst"] >= 0.3
    assert mesh(case.domain, case.size).quality()["sj_worst"] >= 0.3


# ---------------------------------------------------------------- optimize_worst on R^s


def vertex_near_a_corner() -> tuple[np.ndarray, np.ndarray]:
    """A 4 x 4 grid whose interior vertex (1, 1) is pulled to (0.65, 0.7): every corner
    stays convex with a fair scaled Jacobian (0.63), but quad 0 gets short edges (R^s 0.60)."""
    points, quads = grid(4, 4, 4.0, 4.0)
    points[6] = (0.65, 0.7)
    return points, quads


@pytest.mark.parametrize("scale,shift", [(1.0, 0.0), (1e-6, 3.0), (1e7, -2e7)])
def test_optimize_worst_rs_raises_the_least_square_quad(scale: float, shift: float) -> None:
    from shapely.geometry import Polygon

    from quadfront.quality import per_quad_rs
    from quadfront.optimize import optimize_worst
    from quadfront.validate import check

    points, quads = vertex_near_a_corner()
    points = points * scale + shift
    rs0 = per_quad_rs(points, quads)
    sj0 = _scaled_jacobian_min(points, quads).min()
    assert rs0.min() < 0.75 and sj0 > 0.5
    out, raised = optimize_worst(points, quads, None, key="rs", threshold=0.9, sj_keep=0.4)
    rs1 = per_quad_rs(out, quads)
    assert rs1.min() >= rs0.min() + 0.15          # the pulled vertex goes back near (1, 1)
    assert raised >= 1
    assert _scaled_jacobian_min(out, quads).min() >= min(sj0, 0.4) - 1e-12
    rim = boundary_vertex_mask(quads, len(points))
    assert np.array_equal(out[rim], points[rim])
    box = Polygon(np.array([(0, 0), (4, 0), (4, 4), (0, 4)], float) * scale + shift)
    assert check(out, quads, box) == []


def test_optimize_worst_rs_keeps_the_scaled_jacobian_bound() -> None:
    from quadfront.optimize import optimize_worst

    points, quads = random_split_mesh(5, 1)
    points = jiggle(points, quads, 0.1, 1)
    before = _scaled_jacobian_min(points, quads)
    from shapely.geometry import box

    from quadfront.quality import per_quad_rs
    from quadfront.validate import check

    for keep in (0.2, 0.6):
        out, _ = optimize_worst(points, quads, None, key="rs", threshold=0.6, sj_keep=keep)
        assert _scaled_jacobian_min(out, quads).min() >= min(before.min(), keep) - 1e-12
        assert per_quad_rs(out, quads).min() >= per_quad_rs(points, quads).min()
        assert check(out, quads, box(0, 0, 1, 1)) == []
    with pytest.raises(ValueError):
        optimize_worst(points, quads, None, key="angle")


def test_mesh_raises_the_least_square_quads_of_the_paper_lake(learned) -> None:
    """The lake's small islands leave transition quads with short edges (R^s 0.23 for rl
    before the R^s pass); mesh() lifts the worst above 0.3 and keeps the mesh valid."""
    from quadfront.bench.paper import paper_domain
    from quadfront.improve.pipeline import RS_RAISE
    from quadfront.meshing import mesh

    case = paper_domain("lake").case()
    m = mesh(case.domain, case.size, policy="rl")
    learned(m)
    assert not m.validate()
    rep = m.report()
    assert rep["rs_min"] >= 0.3
    assert m.info["rs_raised"] >= 1 and RS_RAISE > 0.3
    assert rep["sj_worst"] >= 0.4
