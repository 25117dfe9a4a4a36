"""Boundary seeding: parity, kept corners, sizes (eq. 1), conformity, scale, bad sizes."""
from __future__ import annotations


import numpy as np
import pytest
import shapely

from quadfront.domain import Domain, Region
from quadfront.errors import DomainError, SizeError
from quadfront.seeding import CORNER_TURN, MIN_SIZE_DIVISOR, Seeds, seed

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def circle(radius: float, n: int = 200, center=(0.0, 0.0)) -> np.ndarray:
    th = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.c_[center[0] + radius * np.cos(th), center[1] + radius * np.sin(th)]


def one(exterior: np.ndarray, *holes: np.ndarray) -> Domain:
    return Domain(regions=(Region(exterior=exterior, holes=tuple(holes)),))


def sine_split() -> Domain:
    """The unit square cut in two by y = 0.5 + 0.1 sin(2 pi x), sampled at 41 points."""
    x = np.linspace(0.0, 1.0, 41)
    curve = np.c_[x, 0.5 + 0.1 * np.sin(2 * np.pi * x)]
    lower = np.vstack(([[0.0, 0.0], [1.0, 0.0]], curve[::-1]))
    upper = np.vstack((curve, [[1.0, 1.0], [0.0, 1.0]]))
    return Domain(regions=(Region(exterior=lower), Region(exterior=upper)))


def island() -> Domain:
    """A square with a circular hole, and the disc filling the hole as a second region."""
    hole = circle(0.2, 64, (0.5, 0.5))
    return Domain(regions=(Region(exterior=SQUARE, holes=(hole[::-1],)), Region(exterior=hole)))


def t_junction() -> Domain:
    """Left half, and the right half split into top and bottom: three regions meet at (.5, .5)."""
    left = np.array([[0, 0], [0.5, 0], [0.5, 0.5], [0.5, 1], [0, 1]], dtype=float)
    bottom = np.array([[0.5, 0], [1, 0], [1, 0.5], [0.5, 0.5]], dtype=float)
    top = np.array([[0.5, 0.5], [1, 0.5], [1, 1], [0.5, 1]], dtype=float)
    return Domain(regions=(Region(exterior=left), Region(exterior=bottom), Region(exterior=top)))


def star(rng: np.random.Generator, n: int) -> np.ndarray:
    th = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    r = rng.uniform(0.3, 1.0, n)
    return np.c_[r * np.cos(th), r * np.sin(th)]


def plate() -> Domain:
    """A rectangle with a rounded notch and two holes (a circle and a triangle)."""
    th = np.linspace(np.pi, 0.0, 30)
    notch = np.c_[1.0 + 0.15 * np.cos(th), 0.15 * np.sin(th)][::-1]
    outer = np.vstack(([[0.0, 0.0]], notch[::-1], [[2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]))
    tri = np.array([[1.5, 0.4], [1.6, 0.7], [1.7, 0.4]])
    return one(outer, circle(0.1, 50, (0.5, 0.5))[::-1], tri)


DOMAINS = {
    "square": (one(SQUARE), 0.1),
    "circle": (one(circle(1.0)), 0.05),
    "plate": (plate(), 0.05),
    "sine_split": (sine_split(), 0.05),
    "island": (island(), 0.05),
    "t_junction": (t_junction(), 0.1),
    "star": (one(star(np.random.default_rng(3), 40)), 0.05),
}


def turns(ring: np.ndarray) -> np.ndarray:
    u = ring - np.roll(ring, 1, axis=0)
    w = np.roll(ring, -1, axis=0) - ring
    cross = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    return np.arctan2(np.abs(cross), np.einsum("ij,ij->i", u, w))


def spacings(s: Seeds, loop: np.ndarray) -> np.ndarray:
    p = s.points[loop]
    return np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)


def signed_area(p: np.ndarray) -> float:
    q = np.roll(p, -1, axis=0)
    return 0.5 * float(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))


def all_loops(s: Seeds):
    for r, loops in enumerate(s.loops):
        for j, loop in enumerate(loops):
            yield r, j, loop


@pytest.mark.parametrize("name", DOMAINS)
def test_every_loop_and_every_chain_between_corners_is_even(name):
    domain, size = DOMAINS[name]
    s = seed(domain, size)
    for _, _, loop in all_loops(s):
        assert len(loop) % 2 == 0 and len(loop) >= 4
        at = np.flatnonzero(s.corner[loop])
        if len(at):
            gaps = np.diff(np.append(at, at[0] + len(loop)))
            assert np.all(gaps % 2 == 0) and np.all(gaps >= 2)


@pytest.mark.parametrize("name", DOMAINS)
def test_corners_are_kept_bitwise_and_flagged(name):
    domain, size = DOMAINS[name]
    s = seed(domain, size)
    kept = {p.tobytes() for p in s.points[s.corner]}
    for region in domain.regions:
        for ring in (region.exterior, *region.holes):
            for p in ring[turns(ring) > CORNER_TURN]:
                assert p.tobytes() in kept


@pytest.mark.parametrize("name", DOMAINS)
def test_seeds_lie_on_their_input_ring(name):
    domain, size = DOMAINS[name]
    s = seed(domain, size)
    for r, j, loop in all_loops(s):
        region = domain.regions[r]
        ring = shapely.LinearRing((region.exterior, *region.holes)[j])
        d = shapely.distance(ring, shapely.points(s.points[loop]))
        assert d.max() < 1e-14


@pytest.mark.parametrize("name", DOMAINS)
def test_loops_are_oriented_with_the_interior_on_the_left(name):
    domain, size = DOMAINS[name]
    s = seed(domain, size)
    assert len(s.loops) == len(domain.regions)
    for r, loops in enumerate(s.loops):
        assert len(loops) == 1 + len(domain.regions[r].holes)
        assert signed_area(s.points[loops[0]]) > 0
        assert all(signed_area(s.points[h]) < 0 for h in loops[1:])


@pytest.mark.parametrize("name", DOMAINS)
def test_arrays_and_boundary_tags_are_consistent(name):
    domain, size = DOMAINS[name]
    s = seed(domain, size)
    n = len(s.points)
    assert s.points.shape == (n, 2) and s.points.dtype == np.float64
    assert s.corner.shape == (n,) and s.corner.dtype == bool
    assert s.size.shape == (n,) and np.all(s.size > 0) and np.all(s.size <= 1.2 * size)
    assert len(np.unique(s.points, axis=0)) == n
    used = np.concatenate([loop for _, _, loop in all_loops(s)])
    assert set(used.tolist()) == set(range(n))
    edges = set()
    for r, j, loop in all_loops(s):
        nxt = np.roll(loop, -1)
        for a, b in zip(loop.tolist(), nxt.tolist()):
            key = (min(a, b), max(a, b))
            edges.add(key)
            assert s.boundary_tag[key] in ("shared", "outer" if j == 0 else "hole")
    assert edges == set(s.boundary_tag)


def test_seeding_is_deterministic():
    a, b = seed(plate(), 0.05), seed(plate(), 0.05)
    assert np.array_equal(a.points, b.points)
    assert all(np.array_equal(x, y) for (_, _, x), (_, _, y) in zip(all_loops(a), all_loops(b)))


def test_straight_sides_get_the_approximate_size():
    s = seed(one(SQUARE), 0.1)
    assert len(s.points) == 40
    np.testing.assert_allclose(spacings(s, s.loops[0][0]), 0.1, rtol=1e-12)
    assert s.corner.sum() == 4
    # 1 / 0.13 = 7.7 edges per side: rounded to an even 8.
    s = seed(one(SQUARE), 0.13)
    np.testing.assert_allclose(spacings(s, s.loops[0][0]), 0.125, rtol=1e-12)


def test_collinear_input_points_do_not_refine_a_straight_side():
    side = np.linspace(0.0, 1.0, 17)[:-1]
    ring = np.vstack((np.c_[side, 0 * side], np.c_[1 + 0 * side, side],
                      np.c_[1 - side, 1 + 0 * side], np.c_[0 * side, 1 - side]))
    s = seed(one(ring), 0.1)
    np.testing.assert_allclose(spacings(s, s.loops[0][0]), 0.1, rtol=1e-9)
    assert s.corner.sum() == 4


def test_a_circle_is_refined_only_when_its_curvature_demands_it():
    s_a = 0.05
    square_spacing = spacings(seed(one(SQUARE), s_a), seed(one(SQUARE), s_a).loops[0][0]).mean()
    large = seed(one(circle(20 * s_a, 400)), s_a)
    assert large.corner.sum() == 0
    assert abs(spacings(large, large.loops[0][0]).mean() / square_spacing - 1) < 0.03
    small = seed(one(circle(s_a, 400)), s_a)
    h = spacings(small, small.loops[0][0])
    assert h.mean() < 0.5 * square_spacing
    assert h.min() > s_a / MIN_SIZE_DIVISOR
    assert len(small.points) >= 12


def test_a_tiny_circle_stops_at_the_size_floor():
    s_a = 0.1
    s = seed(one(circle(s_a / 100, 100)), s_a)
    assert len(s.loops[0][0]) == 4


def test_spacing_is_graded_along_curves_and_across_corners():
    rng = np.random.default_rng(11)
    notch = np.array([[0, 0], [1, 0], [1, 0.5], [0.99, 0.5], [0.99, 0.51], [1, 0.51],
                      [1, 1], [0, 1]], dtype=float)
    cases = [(one(notch), 0.1), (plate(), 0.05), (sine_split(), 0.05)]
    cases += [(one(star(rng, 60)), 0.05) for _ in range(5)]
    kept = []
    for domain, size in cases:
        s = seed(domain, size)
        kept.append(s.kept_for_tolerance)
        # the size function's gradation; an input vertex kept to stay within the boundary
        # tolerance (0.05 h) may sit closer to a seed than that grading (up to about half a
        # spacing, fidelity.pin_steps)
        bound = 1.55 if s.kept_for_tolerance == 0 else 2.2
        for _, _, loop in all_loops(s):
            h = spacings(s, loop)
            ratio = h / np.roll(h, 1)
            assert np.maximum(ratio, 1 / ratio).max() < bound
    assert kept[0] == kept[2] == 0 and sum(kept) > 0          # both bounds are exercised


def test_a_long_side_between_fillets_grows_back_to_the_size():
    """A 100 x 20 box with corner fillets of radius 0.3, at size 1: the fillets' fine seeds
    grade into the sides, which then carry the size (seeded at the fillets' 0.13 all along,
    the box took 26,427 quads); both regions along a shared long edge get the same seeds."""
    import quadfront

    box = shapely.box(0, 0, 100, 20).buffer(-0.3, join_style="mitre").buffer(0.3, quad_segs=32)
    s = seed(quadfront.load(box), 1.0)
    bottom = np.sort(s.points[np.abs(s.points[:, 1]) < 1e-9, 0])
    gaps = np.diff(bottom)
    assert np.median(gaps) == pytest.approx(1.0, rel=0.05)
    assert gaps.min() < 0.3                                  # graded from the fillets
    ratio = gaps[1:] / gaps[:-1]
    assert np.maximum(ratio, 1 / ratio).max() < 1.55
    m = quadfront.mesh(box, size=1.0)
    assert m.validate() == [] and len(m.quads) < 3000
    # two regions sharing the long edge y = 10, rounded corners at its ends on both sides
    top = shapely.box(0, 10, 100, 20).buffer(-0.3, join_style="mitre").buffer(0.3, quad_segs=32)
    low = shapely.box(0, 0, 100, 10).buffer(-0.3, join_style="mitre").buffer(0.3, quad_segs=32)
    two = quadfront.mesh(shapely.MultiPolygon([low, top]), size=1.0)
    assert two.validate() == [] and len(two.quads) < 3000


def test_a_shared_curve_is_seeded_once_and_used_reversed_by_both_regions():
    s = seed(sine_split(), 0.05)
    lower, upper = s.loops[0][0], s.loops[1][0]
    shared_lower = {(a, b) for a, b in zip(lower.tolist(), np.roll(lower, -1).tolist())
                    if s.boundary_tag[(min(a, b), max(a, b))] == "shared"}
    shared_upper = {(a, b) for a, b in zip(upper.tolist(), np.roll(upper, -1).tolist())
                    if s.boundary_tag[(min(a, b), max(a, b))] == "shared"}
    assert len(shared_lower) >= 20
    assert shared_upper == {(b, a) for a, b in shared_lower}
    ids = {i for e in shared_lower for i in e}
    assert len(ids) == len(shared_lower) + 1
    ends = [i for i in ids if s.corner[i]]
    assert sorted(s.points[ends].tolist()) == [[0.0, 0.5], [1.0, 0.5]]
    assert len(s.points) == len(set(lower.tolist()) | set(upper.tolist()))
    counts = {tag: list(s.boundary_tag.values()).count(tag) for tag in ("outer", "shared")}
    assert counts["outer"] + 2 * counts["shared"] == len(lower) + len(upper)


def test_a_closed_shared_curve_hole_and_island_is_conformal():
    s = seed(island(), 0.05)
    hole, disc = s.loops[0][1], s.loops[1][0]
    assert len(hole) == len(disc) >= 16
    assert set(hole.tolist()) == set(disc.tolist())
    k = int(np.flatnonzero(disc == hole[0])[0])
    np.testing.assert_array_equal(np.roll(disc, -k)[1:], hole[::-1][:-1])
    assert all(s.boundary_tag[(min(a, b), max(a, b))] == "shared"
               for a, b in zip(hole.tolist(), np.roll(hole, -1).tolist()))


def test_three_regions_meeting_at_a_straight_point_keep_it():
    s = seed(t_junction(), 0.1)
    centre = int(np.flatnonzero((s.points == [0.5, 0.5]).all(axis=1))[0])
    assert s.corner[centre]
    assert all(centre in loops[0] for loops in s.loops)
    left = s.loops[0][0]
    at = np.flatnonzero(s.corner[left])
    assert np.all(np.diff(at) % 2 == 0)


def test_a_hole_touching_the_exterior_at_one_vertex_keeps_that_vertex():
    outer = np.array([[0, 0], [0.5, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    hole = np.array([[0.5, 0], [0.4, 0.3], [0.6, 0.3]])  # clockwise, touching (0.5, 0)
    s = seed(one(outer, hole), 0.1)
    touch = int(np.flatnonzero((s.points == [0.5, 0.0]).all(axis=1))[0])
    assert s.corner[touch]
    assert touch in s.loops[0][0] and touch in s.loops[0][1]


@pytest.mark.parametrize("name", ["sine_split", "island", "plate", "star"])
def test_seed_counts_do_not_depend_on_scale_or_offset(name):
    domain, size = DOMAINS[name]

    def moved(scale: float, offset: float) -> Domain:
        return Domain(regions=tuple(
            Region(exterior=r.exterior * scale + offset,
                   holes=tuple(h * scale + offset for h in r.holes)) for r in domain.regions))

    base = seed(domain, size)
    for scale, offset in ((1e-6, 0.0), (1.0, 1e7), (1e-6, 1e3)):
        s = seed(moved(scale, offset), size * scale)
        assert len(s.points) == len(base.points)
        assert [len(x) for _, _, x in all_loops(s)] == [len(x) for _, _, x in all_loops(base)]
        assert s.corner.sum() == base.corner.sum()


@pytest.mark.parametrize("bad", [0, -0.1, float("nan"), float("inf"), -float("inf"), "abc",
                                 None])
def test_invalid_sizes_are_refused(bad):
    with pytest.raises(SizeError, match="size must be a positive"):
        seed(one(SQUARE), bad)


def test_a_size_giving_too_many_quads_is_refused_before_seeding():
    # (seeding 1e10 quads' boundary would take hours and gigabytes: refused from the estimate)
    with pytest.raises(SizeError, match=r"size 1e-05 would give about 1\.0e\+10 quads "
                                        r"\(limit 5000000\); use a larger --size"):
        seed(one(SQUARE), 1e-5)
    with pytest.raises(SizeError, match=r"\(limit 1000\)"):
        seed(one(SQUARE), 0.02, max_elements=1000)


def test_overlapping_or_degenerate_rings_are_domain_errors():
    with pytest.raises(DomainError, match="overlaps"):
        seed(Domain(regions=(Region(exterior=SQUARE), Region(exterior=SQUARE))), 0.1)
    with pytest.raises(DomainError, match="ring 0 of region 0 has fewer than 3"):
        seed(one(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]])), 0.1)
    with pytest.raises(DomainError, match="zero area"):
        seed(one(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])), 0.1)


def test_clockwise_exterior_and_closed_rings_are_tolerated():
    closed = np.vstack((SQUARE[::-1], SQUARE[-1:]))
    s = seed(one(closed), 0.1)
    assert len(s.points) == 40 and signed_area(s.points[s.loops[0][0]]) > 0


def test_a_million_seeds():
    """(its speed: `quadfront bench micro --only seed_1m`)"""
    domain = one(circle(1.0, 100_000))
    s = seed(domain, 6e-6, max_elements=10**12)
    assert len(s.points) > 1_000_000
    assert len(s.loops[0][0]) % 2 == 0


# ---------------------------------------------------------------- micro-edges (benign mess)

def _with_micro_edge(ring: np.ndarray, k: int, length: float = 1e-6) -> np.ndarray:
    """``ring`` with a vertex ``length`` after vertex k, 60 degrees off the edge k -> k + 1
    (both ends of the micro-edge turn the boundary by more than 30 degrees, as buffer's do)."""
    d = ring[(k + 1) % len(ring)] - ring[k]
    c, s = np.cos(np.pi / 3), np.sin(np.pi / 3)
    d = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
    extra = ring[k] + length * d / np.linalg.norm(d)
    return np.insert(ring, k + 1, extra, axis=0)


def _femur_like() -> np.ndarray:
    """The reproducer: a smooth shapely-buffered outline with one ~1e-6 edge (217 vertices)."""
    q = 16
    parts = [shapely.Point(-0.46, 0.40).buffer(0.38, quad_segs=q),
             shapely.Point(0.46, 0.38).buffer(0.36, quad_segs=q),
             shapely.Polygon([(-0.84, 0.40), (0.82, 0.38), (0.36, 1.05), (-0.36, 1.05)]),
             shapely.box(-0.36, 0.6, 0.36, 1.8)]
    g = shapely.union_all(parts)
    g = g.buffer(0.12, quad_segs=q).buffer(-0.24, quad_segs=q).buffer(0.12, quad_segs=q)
    g = g.intersection(shapely.box(-2, -2, 2, 1.5))
    return np.asarray(g.exterior.coords)[:-1]


def test_micro_edge_on_a_smooth_curve_is_merged():
    ring = _with_micro_edge(circle(1.0, 120), 7)
    s = seed(one(ring), 0.1)
    e = np.linalg.norm(np.roll(s.points[s.loops[0][0]], -1, 0) - s.points[s.loops[0][0]], axis=1)
    assert e.min() > 0.1 / MIN_SIZE_DIVISOR / 2
    assert s.size.min() >= 0.1 / MIN_SIZE_DIVISOR * 0.5
    assert not s.corner.any()


def test_micro_edge_chamfering_a_corner_keeps_the_corner():
    # a square whose corner (1, 1) is cut by a 1e-6 chamfer: one corner near (1, 1) stays
    ring = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0 - 1e-6], [1.0 - 1e-6, 1.0], [0.0, 1.0]])
    s = seed(one(ring), 0.1)
    c = s.points[s.corner]
    assert len(c) == 4
    assert np.linalg.norm(c - [1.0, 1.0], axis=1).min() < 2e-6


@pytest.mark.parametrize("scale,offset", [(1.0, 0.0), (1e-6, 1e7)])
def test_micro_edge_meshes_valid(scale, offset):
    """(its speed: `quadfront bench micro --only mesh_micro_edge`)"""
    import quadfront

    ring = _femur_like()
    e = np.linalg.norm(np.roll(ring, -1, 0) - ring, axis=1)
    assert e.min() < 1e-5            # the geometry still carries its micro-edge
    m = quadfront.mesh(ring * scale + offset, 0.03 * scale)   # validates
    assert m.validate() == []
    assert m.quality()["sj_worst"] > 0


@pytest.mark.parametrize("k", [0, 13])
def test_micro_edge_on_a_shared_curve_stays_conformal(k):
    # k = 0: the micro-edge starts at the junction (0, 0.5), which must stay exactly
    import quadfront
    from quadfront.topology import boundary_edges

    x = np.linspace(0.0, 1.0, 41)
    curve = np.c_[x, 0.5 + 0.1 * np.sin(2 * np.pi * x)]
    curve = _with_micro_edge(curve, k)
    lower = np.vstack(([[0.0, 0.0], [1.0, 0.0]], curve[::-1]))
    upper = np.vstack((curve, [[1.0, 1.0], [0.0, 1.0]]))
    dom = Domain(regions=(Region(exterior=lower), Region(exterior=upper)))
    m = quadfront.mesh(dom, 0.05)
    assert m.validate() == []
    shared = {k for k, v in m.seeds.boundary_tag.items() if v == "shared"}
    assert shared
    open_edges = {(min(int(a), int(b)), max(int(a), int(b))) for a, b in boundary_edges(m.quads)}
    assert not open_edges & shared                # every shared edge has a quad on both sides
    assert m.seeds.size.min() >= 0.05 / MIN_SIZE_DIVISOR * 0.5
    for junction in ([0.0, 0.5], [1.0, 0.5]):
        assert (m.seeds.points[m.seeds.corner] == junction).all(axis=1).any()


# ---------------------------------------------------------------- grading across rings

def _l_with_tiny_hole(scale: float = 1.0, offset: float = 0.0) -> Domain:
    """An L (re-entrant corner at (1, 1)) with a hole of radius 0.03 one element (0.06) from
    the corner: the hole's seeds are 5x finer than the L's sides."""
    from shapely.affinity import affine_transform

    from quadfront.domain import load

    g = shapely.box(0, 0, 2, 2).difference(shapely.box(1, 1, 2.1, 2.1))
    g = g.difference(shapely.Point(0.93, 0.93).buffer(0.03, quad_segs=24))
    return load(affine_transform(g, [scale, 0, 0, scale, offset, offset]))


@pytest.mark.parametrize("scale, offset", [(1.0, 0.0), (1e-6, 0.0), (1e3, 1e7)])
def test_a_coarse_side_is_graded_toward_a_small_hole_across_a_gap(scale, offset):
    from quadfront.seeding import COARSEN
    from quadfront.sizing import DEFAULT_GRADATION, slope

    s = seed(_l_with_tiny_hole(scale, offset), 0.06 * scale)
    outer, hole = s.loops[0]
    ph = s.points[hole]
    h_hole = spacings(s, hole).max()
    assert h_hole < 0.25 * 0.06 * scale                   # the hole is much finer than s_a
    p = s.points[outer]
    mid = 0.5 * (p + np.roll(p, -1, axis=0))
    dist = np.linalg.norm(mid[:, None, :] - ph[None, :, :], axis=2).min(axis=1)
    bound = COARSEN * (h_hole + slope(DEFAULT_GRADATION) * dist)
    # before the cross-ring bound the corner's edges were 0.0625, 1.57x this bound
    assert (spacings(s, outer) <= bound).all()
    assert (spacings(s, outer).max() > 0.9 * 0.06 * scale)  # far away the side stays coarse


@pytest.mark.parametrize("policy", ["rules", "sl", "rl"])
def test_a_tiny_hole_by_a_reentrant_corner_meshes_without_slivers(policy, learned):
    # rl left a 15-degree sliver (scaled Jacobian 0.26) under the corner's 5x coarser edge
    import quadfront

    m = quadfront.mesh(_l_with_tiny_hole(), 0.06, policy=policy)
    assert m.validate() == []
    assert m.quality()["sj_worst"] >= 0.3
    if policy != "rules":
        learned(m, quadfront.mesh(_l_with_tiny_hole(), 0.06, policy="rules"))
