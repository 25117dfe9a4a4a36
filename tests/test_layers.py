"""Boundary layers (paper §3.1, Fig. 7): validity, measured heights and growth, templates, EPs.

Every test mesh is built here: structured grids of a square with a square hole and of an
annulus, bilinear patch meshes of a 15-degree wedge, an L-shape (a 270-degree reflex corner) and
an L-shape with a sharp spike, and an O-grid around an airfoil with a sharp trailing edge.
"""
from __future__ import annotations

import numpy as np
import pytest

from quadfront import layers
from quadfront.errors import MeshingError
from quadfront.layers import add_layers, layer_heights_report, templates

from quadfront.validate import check as validator_check


# ---------------------------------------------------------------------------------------------
# test meshes
# ---------------------------------------------------------------------------------------------


def _merge(points: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    _, first, inv = np.unique(np.round(points, 9), axis=0, return_index=True,
                              return_inverse=True)
    return points[first], inv.ravel()[quads]


def _patches(corners: np.ndarray, coarse: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Each coarse quad subdivided n x n bilinearly; shared edges get shared points."""
    s = np.linspace(0.0, 1.0, n + 1)
    u, v = np.meshgrid(s, s, indexing="ij")
    w = np.stack([(1 - u) * (1 - v), u * (1 - v), u * v, (1 - u) * v], axis=-1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    cell = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    pts = [w @ corners[q] for q in coarse]
    quads = [cell + k * (n + 1) ** 2 for k in range(len(coarse))]
    return _merge(np.concatenate([p.reshape(-1, 2) for p in pts]), np.concatenate(quads))


def _boundary(quads: np.ndarray) -> np.ndarray:
    """Directed boundary edges (domain on the left)."""
    a, b = quads.ravel(), np.roll(quads, -1, axis=1).ravel()
    both = set(zip(a.tolist(), b.tolist()))
    return np.array([(x, y) for x, y in zip(a.tolist(), b.tolist()) if (y, x) not in both])


def square_hole(h: float = 0.25) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[-2, 2]^2 minus [-1, 1]^2, structured; returns points, quads, hole edges."""
    k = round(4 / h)
    xs = np.linspace(-2.0, 2.0, k + 1)
    x, y = np.meshgrid(xs, xs, indexing="ij")
    pts = np.stack([x.ravel(), y.ravel()], 1)
    idx = np.arange((k + 1) ** 2).reshape(k + 1, k + 1)
    quads = np.array([[idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]]
                      for i in range(k) for j in range(k)
                      if max(abs(xs[i] + xs[i + 1]), abs(xs[j] + xs[j + 1])) > 2.0])
    used = np.unique(quads)
    remap = np.full(len(pts), -1)
    remap[used] = np.arange(len(used))
    pts, quads = pts[used], remap[quads]
    edges = _boundary(quads)
    hole = edges[np.isclose(np.abs(pts[edges]).max(axis=2), 1.0).all(axis=1)]
    return pts, quads, hole


def annulus(nt: int = 64, nr: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """1 <= r <= 3 in polar cells graded outward; returns points, quads, inner-circle edges."""
    r = 3.0 ** np.linspace(0, 1, nr + 1)
    t = np.linspace(0, 2 * np.pi, nt, endpoint=False)
    rr, tt = np.meshgrid(r, t, indexing="ij")
    pts = np.stack([rr * np.cos(tt), rr * np.sin(tt)], -1).reshape(-1, 2)
    idx = np.arange((nr + 1) * nt).reshape(nr + 1, nt)
    quads = np.array([[idx[i, j], idx[i + 1, j], idx[i + 1, (j + 1) % nt], idx[i, (j + 1) % nt]]
                      for i in range(nr) for j in range(nt)])
    edges = _boundary(quads)
    return pts, quads, edges[np.isclose(np.hypot(*pts[edges[:, 0]].T), 1.0)]


def wedge(angle_deg: float = 15.0, n: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A triangle with a sharp tip at the origin, as three quad patches (the tip quad holds
    the whole angle: two adjacent boundary edges)."""
    a = np.radians(angle_deg)
    A = np.zeros(2)
    B = 4 * np.array([np.cos(a / 2), -np.sin(a / 2)])
    C = 4 * np.array([np.cos(a / 2), np.sin(a / 2)])
    G = (A + B + C) / 3
    corners = np.array([A, (A + B) / 2, G, (A + C) / 2, B, (B + C) / 2, C])
    return _patches(corners, np.array([[0, 1, 2, 3], [1, 4, 5, 2], [3, 2, 5, 6]]), n)


def l_shape(n: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """[0, 2] x [0, 1] plus [0, 1] x [1, 2]: a 270-degree reflex corner at (1, 1)."""
    corners = np.array([[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [2, 1], [0, 2], [1, 2]], float)
    return _patches(corners, np.array([[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6]]), n)


def spiked_l(n: int = 2, spike_deg: float = 15.0) -> tuple[np.ndarray, np.ndarray]:
    """An L-shape (reflex corner at the origin) with a sharp spike on its right side."""
    squares = [[x, y] for x in np.arange(-1, 1, 0.5) for y in np.arange(-1, 1, 0.5)
               if not (x >= 0 and y >= 0)]
    corners, coarse = [], []
    for x, y in squares:
        coarse.append(list(range(len(corners), len(corners) + 4)))
        corners += [(x, y), (x + 0.5, y), (x + 0.5, y + 0.5), (x, y + 0.5)]
    B, C, D = np.array([1.0, -1.0]), np.array([1 + 1 / np.tan(np.radians(spike_deg)), -1.0]), \
        np.array([1.0, 0.0])
    G = (B + C + D) / 3
    for quad in ([B, (B + C) / 2, G, (B + D) / 2], [(B + C) / 2, C, (C + D) / 2, G],
                 [(B + D) / 2, G, (C + D) / 2, D]):
        coarse.append(list(range(len(corners), len(corners) + 4)))
        corners += [tuple(v) for v in quad]
    return _patches(np.array(corners, float), np.array(coarse), n)


def airfoil_ogrid(nt: int = 120, nr: int = 20) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """O-grid around a NACA 0012 with a sharp trailing edge (the fluid domain's inner angle is
    360 degrees there); returns points, quads, airfoil edges."""
    beta = np.linspace(0, np.pi, nt // 2 + 1)
    x = 0.5 * (1 - np.cos(beta))
    yt = 0.6 * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3
                - 0.1036 * x**4)
    yt[[0, -1]] = 0.0
    surf = np.vstack([np.stack([x[::-1], yt[::-1]], 1), np.stack([x[1:-1], -yt[1:-1]], 1)])
    m = len(surf)
    ang = np.arctan2(surf[:, 1], surf[:, 0] - 0.5)
    outer = np.stack([0.5 + 6 * np.cos(ang), 6 * np.sin(ang)], 1)
    s = (np.linspace(0, 1, nr + 1) ** 2)[:, None, None]
    pts = (surf[None] * (1 - s) + outer[None] * s).reshape(-1, 2)
    idx = np.arange((nr + 1) * m).reshape(nr + 1, m)
    quads = np.array([[idx[i, j], idx[i + 1, j], idx[i + 1, (j + 1) % m], idx[i, (j + 1) % m]]
                      for i in range(nr) for j in range(m)])
    edges = _boundary(quads)
    return pts, quads, edges[(edges < m).all(axis=1)]


# ---------------------------------------------------------------------------------------------
# invariants
# ---------------------------------------------------------------------------------------------


def _areas(pts: np.ndarray, quads: np.ndarray) -> np.ndarray:
    p = pts[quads]
    d1, d2 = p[:, 2] - p[:, 0], p[:, 3] - p[:, 1]
    return 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])


def _corner_sj(pts: np.ndarray, quads: np.ndarray) -> np.ndarray:
    p = pts[quads]
    e1 = np.roll(p, -1, axis=1) - p
    e2 = np.roll(p, 1, axis=1) - p
    cross = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    return cross / (np.linalg.norm(e1, axis=-1) * np.linalg.norm(e2, axis=-1))


def _on_polyline(xy: np.ndarray, segments: np.ndarray, tol: float) -> np.ndarray:
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    t = np.clip(np.einsum("kij,ij->ki", xy[:, None] - a[None], ab) / np.sum(ab * ab, 1), 0, 1)
    d = np.linalg.norm(xy[:, None] - (a[None] + t[..., None] * ab[None]), axis=-1)
    return d.min(axis=1) <= tol


def _ep_count(quads: np.ndarray, n: int) -> int:
    a, b = quads.ravel(), np.roll(quads, -1, axis=1).ravel()
    keys, counts = np.unique(np.minimum(a, b) * n + np.maximum(a, b), return_counts=True)
    val = np.bincount(keys // n, minlength=n) + np.bincount(keys % n, minlength=n)
    bnd = np.zeros(n, bool)
    bnd[keys[counts == 1] // n] = bnd[keys[counts == 1] % n] = True
    return int(np.count_nonzero((val > 0) & ~bnd & (val != 4)))


def assert_valid(pts_in: np.ndarray, quads_in: np.ndarray, res: layers.LayerResult) -> None:
    """Strictly convex CCW quads, conformal, same area, same boundary; and the validator."""
    pts, quads = res.points, res.quads
    assert np.array_equal(pts[: len(pts_in)], pts_in), "input points moved"
    assert _corner_sj(pts, quads).min() > layers.MIN_SCALED_JACOBIAN
    area_in = _areas(pts_in, quads_in).sum()
    assert np.isclose(_areas(pts, quads).sum(), area_in, rtol=1e-12)
    n = len(pts)
    a, b = quads.ravel(), np.roll(quads, -1, axis=1).ravel()
    directed = a * n + b
    assert len(np.unique(directed)) == len(directed), "an edge is used twice the same way"
    undirected, counts = np.unique(np.minimum(a, b) * n + np.maximum(a, b), return_counts=True)
    assert counts.max() <= 2
    assert np.array_equal(np.unique(quads), np.arange(n)), "unused or missing vertices"
    # every boundary edge of the output lies on the input boundary (so interior edges are
    # used by exactly two quads: no hanging vertices, no gaps)
    seg = pts_in[_boundary(quads_in)]
    bnd = undirected[counts == 1]
    mids = 0.5 * (pts[bnd // n] + pts[bnd % n])
    scale = np.ptp(pts_in, axis=0).max()
    assert _on_polyline(mids, seg, 1e-9 * scale).all()
    assert _on_polyline(pts[np.unique(np.concatenate([bnd // n, bnd % n]))], seg,
                        1e-9 * scale).all()
    assert len(res.region) == len(quads)
    assert res.eps_added == _ep_count(quads, n) - _ep_count(quads_in, len(pts_in))
    assert validator_check(pts, quads) == []


def assert_heights(res: layers.LayerResult, T: float, G: float, n_layers: int) -> None:
    """The paper-style targets: first height within 5% of T, growth within 10% of G."""
    assert abs(res.first_height - T) <= 0.05 * T, res.first_height
    if n_layers > 1:
        assert abs(res.growth - G) <= 0.10 * G, res.growth
    rep = layer_heights_report(res.points, res.quads, res.boundary_edges, n_layers)
    assert rep["first_height_median"] == pytest.approx(res.first_height)


# ---------------------------------------------------------------------------------------------
# validity and measured heights, 1 to 10 layers
# ---------------------------------------------------------------------------------------------


def _cases():
    p, q, hole = square_hole()
    yield "square_hole", p, q, hole, 0.002
    p, q, hole = annulus()
    yield "annulus", p, q, hole, 0.001
    p, q = wedge(15.0)
    yield "wedge15", p, q, _boundary(q), 0.002
    p, q = l_shape()
    yield "l_shape", p, q, _boundary(q), 0.002
    p, q = spiked_l()
    yield "spiked_l", p, q, _boundary(q), 0.002
    p, q, foil = airfoil_ogrid()
    yield "airfoil", p, q, foil, 0.0002


CASES = {name: rest for name, *rest in _cases()}


@pytest.mark.parametrize("n_layers", range(1, 11))
@pytest.mark.parametrize("name", list(CASES))
def test_layers_valid_with_measured_height_and_growth(name: str, n_layers: int) -> None:
    pts, quads, edges, T = CASES[name]
    G = 1.2
    res = add_layers(pts, quads, edges, n_layers=n_layers, thickness=T, growth=G)
    assert_valid(pts, quads, res)
    assert_heights(res, T, G, n_layers)
    assert res.n_layers == n_layers
    assert len(res.quads) > len(quads)


@pytest.mark.parametrize("growth", [1.0, 1.1, 1.5])
def test_growth_ratios_are_measured(growth: float) -> None:
    pts, quads, hole = square_hole()
    res = add_layers(pts, quads, hole, n_layers=6, thickness=0.004, growth=growth)
    assert_valid(pts, quads, res)
    assert_heights(res, 0.004, growth, 6)
    assert res.warnings == []


def test_straight_wall_heights_are_exact() -> None:
    """On the square hole's straight faces every layer is exactly T * G^i high."""
    pts, quads, hole = square_hole()
    T, G, N = 0.003, 1.25, 5
    res = add_layers(pts, quads, hole, n_layers=N, thickness=T, growth=G)
    rep = layer_heights_report(res.points, res.quads, res.boundary_edges, N)
    np.testing.assert_allclose(np.median(rep["first_heights"]), T, rtol=1e-9)
    np.testing.assert_allclose(rep["growth_median"], G, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# templates and EPs
# ---------------------------------------------------------------------------------------------


def test_sharp_convex_corner_uses_template_d_without_eps() -> None:
    """The 15-degree tip (and the two 82.5-degree corners) are quads with two adjacent boundary
    edges: template (d) there, which adds no EP; the new boundary vertices lie on the edges."""
    pts, quads = wedge(15.0)
    res = add_layers(pts, quads, _boundary(quads), n_layers=4, thickness=0.004, growth=1.2)
    assert_valid(pts, quads, res)
    assert res.template_counts["d"] == 3
    assert res.template_counts["c"] == 0
    assert res.eps_added == 0
    assert sum(len(v) for v in res.edge_splits.values()) == 3 * 2 * 4
    tip = res.boundary_edges[(res.boundary_edges == 0).any(axis=1)]
    assert len(tip) == 2                              # the tip vertex stays a mesh vertex


def test_template_d_preferred_over_c(monkeypatch: pytest.MonkeyPatch) -> None:
    """Forcing template (c) everywhere it is valid costs one valence-3 EP per corner; (d)
    gives the same layers with none."""
    pts, quads = l_shape()
    edges = _boundary(quads)
    with_d = add_layers(pts, quads, edges, n_layers=3, thickness=0.005, growth=1.2)
    monkeypatch.setattr(templates, "D_OVER_C", 1e9)
    with_c = add_layers(pts, quads, edges, n_layers=3, thickness=0.005, growth=1.2)
    for res in (with_d, with_c):
        assert_valid(pts, quads, res)
        assert_heights(res, 0.005, 1.2, 3)
    assert with_d.template_counts["c"] == 0 and with_d.template_counts["d"] == 5
    assert with_c.template_counts["c"] == 5 and with_c.template_counts["d"] == 0
    assert with_c.eps_added == with_d.eps_added + 5


def test_reflex_corner_uses_template_b() -> None:
    """The 270-degree corner of the L (three quads around it) gets template (b): its
    innermost corner vertex has valence 3; the split's diagonal raises one more vertex."""
    pts, quads = l_shape()
    res = add_layers(pts, quads, _boundary(quads), n_layers=5, thickness=0.004, growth=1.2)
    assert_valid(pts, quads, res)
    assert res.template_counts["b"] == 1
    assert res.eps_added == 2
    corner = int(np.flatnonzero(np.all(pts == [1.0, 1.0], axis=1))[0])
    n = len(res.points)
    a, b = res.quads.ravel(), np.roll(res.quads, -1, axis=1).ravel()
    keys = np.unique(np.minimum(a, b) * n + np.maximum(a, b))
    val = np.bincount(keys // n, minlength=n) + np.bincount(keys % n, minlength=n)
    near = np.linalg.norm(res.points - pts[corner], axis=1) < 0.01
    assert (val[near] == 3).sum() == 1               # one valence-3 EP at the reflex corner


def test_merged_b_on_a_straight_boundary() -> None:
    """A boundary vertex with two interior edges on a straight wall shares one stack between
    them (one EP, layers orthogonal to the wall) instead of wrapping template (b) around it."""
    corners = np.array([[0, 0], [2, 0], [2, 2], [0.8, 1], [0, 2], [-0.8, 1], [-2, 2], [-2, 0]])
    pts, quads = _patches(corners.astype(float),
                          np.array([[0, 1, 2, 3], [0, 3, 4, 5], [0, 5, 6, 7]]), 3)
    edges = _boundary(quads)
    wall = edges[(np.abs(pts[edges][:, :, 1]) < 1e-12).all(axis=1)]
    res = add_layers(pts, quads, wall, n_layers=4, thickness=0.004, growth=1.2)
    assert_valid(pts, quads, res)
    assert res.template_counts["b_merged"] == 1 and res.template_counts["b"] == 0
    assert res.eps_added == 1
    assert_heights(res, 0.004, 1.2, 4)


def test_merged_b_with_three_interior_edges() -> None:
    """Three interior edges at a boundary vertex on a straight wall: one shared stack and one
    EP, where template (b) in the two middle quads would add up to four."""
    corners = np.array([[0, 0], [2, 0], [2, 1.6], [1.2, 1.2], [0.9, 2.3], [0, 1.6],
                        [-0.9, 2.3], [-1.2, 1.2], [-2, 1.6], [-2, 0]], float)
    coarse = np.array([[0, 1, 2, 3], [0, 3, 4, 5], [0, 5, 6, 7], [0, 7, 8, 9]])
    pts, quads = _patches(corners, coarse, 2)
    assert _corner_sj(pts, quads).min() > 0
    edges = _boundary(quads)
    wall = edges[(np.abs(pts[edges][:, :, 1]) < 1e-12).all(axis=1)]
    res = add_layers(pts, quads, wall, n_layers=5, thickness=0.003, growth=1.2)
    assert_valid(pts, quads, res)
    assert res.template_counts["b"] == 0 and res.template_counts["b_merged"] == 2
    assert res.eps_added == 1
    assert_heights(res, 0.003, 1.2, 5)


def test_sliver_fan_at_a_sharp_trailing_edge() -> None:
    """A trailing-edge vertex (inner angle 345 degrees) in a fan of twelve 29-degree quads:
    template (b) wraps the layers around it, the slivers between share stacks; valid."""
    half = np.radians(7.5)
    phis = np.linspace(-np.pi + half, np.pi - half, 13)
    ring = np.stack([np.cos(phis), np.sin(phis)], 1)
    mid = 0.5 * (phis[1:] + phis[:-1])
    outer = 1.5 * np.stack([np.cos(mid), np.sin(mid)], 1)
    pts = np.vstack([[0.0, 0.0], ring, outer])
    quads = np.array([[0, 1 + j, 14 + j, 2 + j] for j in range(12)])
    edges = np.array([[0, 1], [13, 0]])
    for n_layers in (1, 4, 10):
        res = add_layers(pts, quads, edges, n_layers=n_layers, thickness=0.005, growth=1.2)
        assert_valid(pts, quads, res)
        assert res.template_counts["b"] >= 1 and res.template_counts["b_merged"] >= 1
        assert_heights(res, 0.005, 1.2, n_layers)


def test_sharp_trailing_edge_and_spike_stay_valid() -> None:
    """Sharp trailing edge (inner angle 360 degrees in the fluid) and a 15-degree spike with a
    reflex corner: valid, non-inverted, for thin and for thick stacks."""
    pts, quads, foil = airfoil_ogrid()
    for T in (1e-5, 2e-4, 5e-3):
        res = add_layers(pts, quads, foil, n_layers=8, thickness=T, growth=1.3)
        assert_valid(pts, quads, res)
    pts, quads = spiked_l(spike_deg=10.0)
    for T in (1e-4, 1e-2, 0.05):
        res = add_layers(pts, quads, _boundary(quads), n_layers=10, thickness=T, growth=1.2)
        assert_valid(pts, quads, res)


# ---------------------------------------------------------------------------------------------
# thin elements, chains, regions, snapping
# ---------------------------------------------------------------------------------------------


def test_too_thick_stack_is_thinned_and_warned() -> None:
    pts, quads, hole = square_hole()
    res = add_layers(pts, quads, hole, n_layers=5, thickness=0.02, growth=1.3)
    assert_valid(pts, quads, res)
    assert res.warnings and all("thinned" in w for w in res.warnings)
    assert "(" in res.warnings[0]                          # names where
    # the first height is kept (the growth gives way first) while it fits
    assert res.first_height == pytest.approx(0.02, rel=1e-6)
    assert res.growth < 1.3
    thicker = add_layers(pts, quads, hole, n_layers=10, thickness=0.02, growth=1.3)
    assert_valid(pts, quads, thicker)
    assert thicker.first_height < 0.02 and "first height lowered" in thicker.warnings[0]


def test_open_chain_ends_at_corners() -> None:
    """Layers on the L's bottom wall only: they end on the side walls, whose new vertices
    stay on the boundary."""
    pts, quads = l_shape()
    edges = _boundary(quads)
    bottom = edges[(np.abs(pts[edges][:, :, 1]) < 1e-12).all(axis=1)]
    res = add_layers(pts, quads, bottom, n_layers=6, thickness=0.003, growth=1.2)
    assert_valid(pts, quads, res)
    assert_heights(res, 0.003, 1.2, 6)
    assert len(res.edge_splits) == 2                       # the two side walls


def test_open_chain_on_a_curve_snaps_to_the_curve() -> None:
    """A chain ending mid-circle: its layers end on the circle; with ``boundary_on_curve`` the
    new boundary vertices land on the true curve."""
    pts, quads, hole = annulus()
    nxt = dict(hole.tolist())
    chain, v = [], int(hole[0, 0])
    for _ in range(20):
        chain.append((v, nxt[v]))
        v = nxt[v]
    chain = np.array(chain)

    def on_circle(xy: np.ndarray) -> np.ndarray:
        return xy / np.linalg.norm(xy, axis=1, keepdims=True)

    res = add_layers(pts, quads, chain, n_layers=5, thickness=0.002, growth=1.2,
                     boundary_on_curve=on_circle)
    new = np.array([i for ids in res.edge_splits.values() for i in ids])
    assert len(new) == 2 * 5
    np.testing.assert_allclose(np.linalg.norm(res.points[new], axis=1), 1.0, atol=1e-12)
    assert _corner_sj(res.points, res.quads).min() > layers.MIN_SCALED_JACOBIAN
    assert_heights(res, 0.002, 1.2, 5)


def test_regions_are_carried_and_conformal() -> None:
    """A hole spanning two regions: the layers cross the interface conformally and every new
    quad keeps its parent's region."""
    pts, quads, hole = square_hole()
    region = (pts[quads].mean(axis=1)[:, 0] > 0).astype(np.int32)
    res = add_layers(pts, quads, hole, n_layers=4, thickness=0.004, growth=1.2, region=region)
    assert_valid(pts, quads, res)
    side = (res.points[res.quads].mean(axis=1)[:, 0] > 0).astype(np.int32)
    assert np.array_equal(res.region, side)


def test_reversed_edges_are_accepted() -> None:
    pts, quads, hole = square_hole()
    a = add_layers(pts, quads, hole, n_layers=3, thickness=0.004)
    b = add_layers(pts, quads, hole[:, ::-1], n_layers=3, thickness=0.004)
    assert np.array_equal(a.quads, b.quads) and np.array_equal(a.points, b.points)


def test_random_jittered_meshes_always_valid() -> None:
    rng = np.random.default_rng(7)
    for trial in range(12):
        pts, quads = (wedge(rng.uniform(10, 60)) if trial % 3 == 0 else
                      l_shape() if trial % 3 == 1 else spiked_l())
        edges = _boundary(quads)
        bnd = np.zeros(len(pts), bool)
        bnd[edges.ravel()] = True
        pts = pts.copy()
        pts[~bnd] += rng.uniform(-0.02, 0.02, size=((~bnd).sum(), 2))
        N = int(rng.integers(1, 11))
        T = 10 ** rng.uniform(-4, -1.5)
        res = add_layers(pts, quads, edges, n_layers=N, thickness=T,
                         growth=rng.uniform(1.0, 1.4))
        assert_valid(pts, quads, res)


def test_zero_layers_is_the_input() -> None:
    pts, quads, hole = square_hole()
    res = add_layers(pts, quads, hole, n_layers=0, thickness=0.01)
    assert np.array_equal(res.quads, quads) and res.eps_added == 0 and res.warnings == []


# ---------------------------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------------------------


def test_shared_edge_is_refused() -> None:
    pts, quads, _ = square_hole()
    interior = np.array([[quads[0, 1], quads[0, 2]]])
    edges = _boundary(quads)
    assert not any((e == interior[0]).all() or (e == interior[0, ::-1]).all() for e in edges)
    with pytest.raises(MeshingError, match="shared by two quads"):
        add_layers(pts, quads, interior, n_layers=2, thickness=0.01)


def test_not_an_edge_is_refused() -> None:
    pts, quads, _ = square_hole()
    with pytest.raises(MeshingError, match="not an edge"):
        add_layers(pts, quads, np.array([[quads[0, 0], quads[0, 2]]]), n_layers=2,
                   thickness=0.01)


def test_invalid_input_quad_is_refused() -> None:
    pts, quads, hole = square_hole()
    bad = quads.copy()
    q = int(np.flatnonzero(np.isin(quads, hole).any(axis=1))[0])
    bad[q] = bad[q, ::-1]
    with pytest.raises(MeshingError, match="not strictly convex"):
        add_layers(pts, bad, hole, n_layers=2, thickness=0.01)


@pytest.mark.parametrize("kw, match", [
    ({"n_layers": -1, "thickness": 0.01}, "n_layers"),
    ({"n_layers": 2.5, "thickness": 0.01}, "n_layers"),
    ({"n_layers": 2, "thickness": 0.0}, "thickness"),
    ({"n_layers": 2, "thickness": 0.01, "growth": -1.0}, "growth"),
])
def test_bad_options_are_refused(kw: dict, match: str) -> None:
    pts, quads, hole = square_hole()
    with pytest.raises(MeshingError, match=match):
        add_layers(pts, quads, hole, **kw)


def test_heights_report_on_a_hand_made_stack() -> None:
    """Three cells stacked on the edge (0,0)-(1,0) with heights 0.1, 0.2, 0.4."""
    ys = [0.0, 0.1, 0.3, 0.7]
    pts = np.array([[x, y] for y in ys for x in (0.0, 1.0)])
    quads = np.array([[2 * i, 2 * i + 1, 2 * i + 3, 2 * i + 2] for i in range(3)])
    rep = layer_heights_report(pts, quads, np.array([[0, 1]]), 3)
    assert rep["first_height_median"] == pytest.approx(0.1)
    assert rep["growth_median"] == pytest.approx(2.0)
    np.testing.assert_allclose(rep["growth"], [2.0, 2.0])


def test_stack_height():
    from quadfront.layers import stack_height

    assert stack_height(3, 1.0, 2.0) == pytest.approx(7.0)
    assert stack_height(4, 0.5, 1.0) == pytest.approx(2.0)
