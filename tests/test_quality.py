"""The quality report (DESIGN.md "Quality report"; paper eqs. 11-13, Table 2) on hand-made meshes."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quadfront import quality, topology


def grid(nx: int, ny: int, h: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """An nx-by-ny grid of h-sized counter-clockwise quads on [0, nx h] x [0, ny h]."""
    x, y = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0))
    pts = np.column_stack([x.ravel(), y.ravel()]) * h
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    v = (j * (nx + 1) + i).ravel()
    return pts, np.column_stack([v, v + 1, v + nx + 2, v + nx + 1])


def fan(k: int) -> tuple[np.ndarray, np.ndarray]:
    """A regular 2k-gon split into k quads around its centre (centre valence k)."""
    t = np.linspace(0.0, 2.0 * np.pi, 2 * k, endpoint=False)
    pts = np.vstack([[0.0, 0.0], np.column_stack([np.cos(t), np.sin(t)])])
    ring = np.arange(1, 2 * k + 1)
    quads = [[0, ring[2 * i], ring[2 * i + 1], ring[(2 * i + 2) % (2 * k)]] for i in range(k)]
    return pts, np.array(quads)


def quad_in_quad() -> tuple[np.ndarray, np.ndarray]:
    """A square split into an inner square and four trapezoids: four adjacent valence-3 EPs."""
    outer = [[0, 0], [3, 0], [3, 3], [0, 3]]
    inner = [[1, 1], [2, 1], [2, 2], [1, 2]]
    pts = np.array(outer + inner, dtype=float)
    quads = np.array([[0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7], [4, 5, 6, 7]])
    return pts, quads


def test_unit_grid_report_exact() -> None:
    pts, quads = grid(2, 2)
    r = quality.report(pts, quads, time_s=0.25)
    assert r == {
        "vertices": 9, "quads": 4,
        "angle_min": 90.0, "angle_max": 90.0,
        "sj_worst": 1.0, "sj_mean": 1.0, "sj_best": 1.0,
        "aspect_best": 1.0, "aspect_worst": 1.0,
        "ep": 0, "ep_frac": 0.0, "cep": 0, "cep_frac": 0.0,
        "boundary_irregular": 0, "boundary_irregular_frac": 0.0,
        "rs_mean": 1.0, "rs_min": 1.0, "r_ep": 1.0, "r_fin": 2.0,
        "time_s": 0.25,
    }


def test_boundary_irregularity_counts_quads_against_the_angle() -> None:
    # an L of two quads meeting along a diagonal: the 90-degree corner at the origin has two
    # quads (ideal one), the 270-degree corner at (1, 1) two (ideal three)
    pts = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], dtype=float)
    quads = np.array([[0, 1, 2, 3], [0, 3, 4, 5]])
    r = quality.report(pts, quads)
    assert r["boundary_irregular"] == 2
    assert r["boundary_irregular_frac"] == pytest.approx(2 / 6)
    assert list(quality.boundary_ideal(np.array([30.0, 90.0, 180.0, 270.0, 359.0]))) == [
        1, 1, 2, 3, 4]


def test_report_is_plain_json() -> None:
    pts, quads = fan(3)
    r = quality.report(pts, quads)
    assert "time_s" not in r
    assert json.loads(json.dumps(r)) == r
    for key, value in r.items():
        assert type(value) in (int, float), key


def test_valence_and_boundary_of_grid() -> None:
    pts, quads = grid(2, 2)
    val = topology.valence(quads, len(pts))
    assert val.tolist() == [2, 3, 2, 3, 4, 3, 2, 3, 2]
    b = topology.boundary_edges(quads)
    assert b.shape == (8, 2)
    assert sorted(np.unique(b).tolist()) == [0, 1, 2, 3, 5, 6, 7, 8]
    # oriented as in the quads: the domain lies on the left, so the loop encloses +area
    p, q = pts[b[:, 0]], pts[b[:, 1]]
    assert 0.5 * np.sum(p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]) == pytest.approx(4.0)
    sides = {tuple(e) for quad in quads for e in zip(quad, np.roll(quad, -1))}
    assert all(tuple(e) in sides for e in b)
    assert topology.boundary_vertex_mask(quads, len(pts)).sum() == 8


@pytest.mark.parametrize(("k", "valence"), [(3, 3), (5, 5)])
def test_single_ep_at_fan_centre(k: int, valence: int) -> None:
    pts, quads = fan(k)
    assert topology.valence(quads, len(pts))[0] == valence
    r = quality.report(pts, quads)
    n = 2 * k + 1
    assert (r["vertices"], r["quads"], r["ep"], r["cep"]) == (n, k, 1, 0)
    assert r["ep_frac"] == pytest.approx(1 / n)
    assert r["r_ep"] == pytest.approx(1 - 1 / n)
    assert r["sj_worst"] > 0


def test_close_ep_pairs() -> None:
    pts, quads = quad_in_quad()
    r = quality.report(pts, quads)
    assert (r["ep"], r["cep"]) == (4, 4)          # the inner square: four EPs, four EP-EP edges
    assert r["ep_frac"] == r["cep_frac"] == 0.5
    assert r["r_ep"] == pytest.approx(0.25)        # eq. 12
    rs = quality.per_quad_rs(pts, quads)
    assert r["r_fin"] == pytest.approx(0.25 * rs.mean() + 0.25 * rs.min())   # eq. 13


def test_boundary_vertices_override() -> None:
    pts, quads = quad_in_quad()
    assert quality.report(pts, quads, boundary_vertices=np.arange(8))["ep"] == 0
    mask = np.zeros(8, dtype=bool)
    mask[:4] = True
    assert quality.report(pts, quads, boundary_vertices=mask)["ep"] == 4


def test_rs_of_known_shapes() -> None:
    rect = np.array([[0, 0], [2, 0], [2, 1], [0, 1.0]])
    s3 = math.sqrt(3.0) / 2.0
    rhombus = np.array([[0, 0], [1, 0], [1.5, s3], [0.5, s3]])
    for pts, rs, sj in [(rect, 0.5 ** (1 / 3), 1.0),
                        (rhombus, (4 / 9) ** (1 / 3), s3)]:
        q = np.array([[0, 1, 2, 3]])
        assert quality.per_quad_rs(pts, q)[0] == pytest.approx(rs)
        assert quality.per_quad_scaled_jacobian(pts, q)[0] == pytest.approx(sj)
    r = quality.report(rhombus, np.array([[0, 1, 2, 3]]))
    assert (r["angle_min"], r["angle_max"]) == pytest.approx((60.0, 120.0))
    assert quality.per_quad_aspect_ratio(rect, np.array([[0, 1, 2, 3]]))[0] == 2.0


def test_inverted_and_nonconvex_quads_score_zero() -> None:
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    cw = np.array([[0, 3, 2, 1]])
    assert quality.per_quad_scaled_jacobian(square, cw)[0] == pytest.approx(-1.0)
    assert quality.per_quad_rs(square, cw)[0] == 0.0
    dart = np.array([[0, 0], [2, 0], [2, 2], [1, 0.5]])
    q = np.array([[0, 1, 2, 3]])
    assert quality.per_quad_scaled_jacobian(dart, q)[0] < 0
    assert quality.per_quad_rs(dart, q)[0] == 0.0
    assert quality.report(dart, q)["angle_max"] > 180.0


def test_degenerate_quad_is_finite() -> None:
    pts = np.array([[0, 0], [1, 0], [1, 0], [0, 1.0]])
    r = quality.report(pts, np.array([[0, 1, 2, 3]]))
    assert r["sj_worst"] == 0.0 and r["rs_min"] == 0.0 and r["aspect_worst"] == math.inf


def test_empty_mesh() -> None:
    r = quality.report(np.zeros((0, 2)), np.zeros((0, 4), dtype=int))
    assert r["quads"] == 0 and r["sj_worst"] is None and r["ep"] == 0
    assert quality.format_summary(r) == "0 quads, 0 vertices"
    assert topology.boundary_edges(np.zeros((0, 4), dtype=int)).shape == (0, 2)


@pytest.mark.parametrize(("scale", "offset"), [(1e-6, 0.0), (1.0, 1e7), (1e3, -3e5)])
def test_report_invariant_under_scale_and_offset(scale: float, offset: float) -> None:
    rng = np.random.default_rng(1)
    pts, quads = grid(6, 5)
    pts = pts + rng.uniform(-0.2, 0.2, pts.shape)
    base = quality.report(pts, quads)
    moved = quality.report(pts * scale + offset, quads)
    assert moved.keys() == base.keys()
    for key in base:
        assert moved[key] == pytest.approx(base[key], rel=1e-6, abs=1e-9), key


def test_table2_row_and_summary() -> None:
    pts, quads = quad_in_quad()
    r = quality.report(pts, quads, time_s=0.05)
    row = quality.table2_row(r)
    assert list(row) == list(quality.TABLE2_COLUMNS)
    assert row["mesh_size"] == [8, 5]
    assert row["valence"] == [4, 4]
    assert row["jacobian"] == [r["sj_worst"], r["sj_best"]]
    assert row["angle"] == [r["angle_min"], r["angle_max"]]
    assert row["aspect_ratio"] == [r["aspect_best"], r["aspect_worst"]]
    assert row["time"] == 0.05
    assert quality.table2_row(quality.report(pts, quads))["time"] is None
    assert quality.format_summary(r) == (
        f"5 quads, 8 vertices, 0.05 s; scaled Jacobian worst {r['sj_worst']:.2f} "
        f"mean {r['sj_mean']:.2f}; EP 50.0%"
    )


def test_numbering_does_not_matter() -> None:
    rng = np.random.default_rng(2)
    pts, quads = grid(7, 4)
    pts = pts + rng.uniform(-0.2, 0.2, pts.shape)
    perm = rng.permutation(len(pts))
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    shuffled = np.roll(inv[quads], 1, axis=1)[rng.permutation(len(quads))]
    assert quality.report(pts[perm], shuffled) == pytest.approx(quality.report(pts, quads))


def test_large_mesh() -> None:
    """250k quads (its speed: `quadfront bench micro --only quality_250k`)."""
    pts, quads = grid(500, 500)
    r = quality.report(pts, quads)
    assert r["quads"] == 250_000 and r["ep"] == 0


def test_per_quad_measures_in_chunks_are_bitwise_the_same(monkeypatch) -> None:
    """SJ, R^s, aspect ratio and the corner SJ are computed a chunk of quads at a time: bit for
    bit the values of one pass over all the quads (inverted and flat quads included)."""
    rng = np.random.default_rng(11)
    pts, quads = grid(40, 25)
    pts = pts + rng.normal(0.0, 0.3, pts.shape)
    pts[7] = pts[8]                                      # a zero-length edge
    measures = (quality.per_quad_scaled_jacobian, quality.per_quad_rs,
                quality.per_quad_aspect_ratio, quality.corner_sj)
    monkeypatch.setattr(quality, "QUAD_CHUNK", 1 << 30)
    whole = [f(pts, quads) for f in measures]
    assert (whole[0] <= 0).any() and (whole[0] > 0.5).any()
    for chunk in (1, 3, 64):
        monkeypatch.setattr(quality, "QUAD_CHUNK", chunk)
        for f, ref in zip(measures, whole):
            got = f(pts, quads)
            assert got.shape == ref.shape and got.dtype == ref.dtype
            assert np.array_equal(got.view(np.uint64), ref.view(np.uint64))
