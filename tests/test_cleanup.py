"""The topological clean-up of extraordinary points (quadfront.improve.cleanup)."""

from __future__ import annotations

import numpy as np
import pytest

from quadfront import quality
from quadfront.bench.suites import heldout
from quadfront.improve.cleanup import reduce_eps
from quadfront.meshing import mesh
from quadfront.validate import check


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0))
    points = np.stack([x.ravel(), y.ravel()], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], axis=-1)
    return points, quads.reshape(-1, 4)


def split_vertex(points, quads, v, x, y):
    """Split v into v (moved up) and a new vertex (moved down) along x-v-y: a 3-5-3-5 quad."""
    p = points.copy()
    lo = len(p)
    p = np.vstack([p, p[v] - [0.0, 0.25]])
    p[v] = p[v] + [0.0, 0.25]
    q = quads.copy()
    for i, t in enumerate(q):
        if v in t and p[t[t != v]][:, 1].mean() < points[v, 1]:
            q[i][t == v] = lo
    q = np.vstack([q, [[x, lo, y, v]]])
    return p, q


def eps(points, quads):
    r = quality.report(points, quads)
    return r["ep"], r["cep"]


def compact(points, quads):
    used = np.unique(quads)
    return points[used], np.searchsorted(used, quads)


def test_collapse_removes_a_3_5_3_5_quad() -> None:
    points, quads = grid(6)
    v, x, y = 3 * 7 + 3, 3 * 7 + 2, 3 * 7 + 4
    p, q = split_vertex(points, quads, v, x, y)
    assert check(p, q) == []
    assert eps(p, q) == (4, 4)
    out_p, out_q, _, counts = reduce_eps(p, q)
    out_p, out_q = compact(out_p, out_q)
    assert counts["ep_collapse"] == 1
    assert len(out_q) == 36 and eps(out_p, out_q) == (0, 0)
    assert check(out_p, out_q) == []
    # the mesh boundary never moves
    b = np.isin(points[:, 0], [0, 6]) | np.isin(points[:, 1], [0, 6])
    assert {tuple(r) for r in points[b]} <= {tuple(r) for r in out_p}


def test_fixed_vertices_are_never_merged_or_moved() -> None:
    points, quads = grid(6)
    v, x, y = 3 * 7 + 3, 3 * 7 + 2, 3 * 7 + 4
    p, q = split_vertex(points, quads, v, x, y)
    fixed = np.zeros(len(p), bool)
    fixed[v] = True
    out_p, out_q, _, counts = reduce_eps(p, q, fixed=fixed)
    assert np.array_equal(out_p[v], p[v])
    assert v in out_q
    assert counts["ep_collapse"] == 0 or len(np.unique(out_q)) < len(p)
    assert check(*compact(out_p, out_q)) == []


@pytest.mark.parametrize("name", ["star8_sharp", "disc_3_sectors", "coastline", "glyph_8"])
def test_mesh_cleanup_lowers_eps_and_stays_valid(name: str) -> None:
    (case,) = heldout(names=[name])
    raw = mesh(case.domain, case.size, cleanup=False)
    clean = mesh(case.domain, case.size)
    assert clean.validate() == []
    r0, r1 = raw.quality(), clean.quality()
    assert r1["ep"] + r1["cep"] < r0["ep"] + r0["cep"]
    assert r1["sj_worst"] >= min(r0["sj_worst"], 0.3) - 1e-9
    edits = clean.info["cleanup_edits"]
    assert edits["ep_collapse"] + edits["ep_flip"] > 0
    assert "ep_flip" not in clean.info["fallbacks"]   # post-processing, not a guard fallback
    # seeds (boundary and shared curves) are kept exactly
    n = len(clean.seeds.points)
    assert np.array_equal(clean.points[:n], clean.seeds.points)


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_cleanup_does_not_depend_on_scale(scale: float) -> None:
    (case,) = heldout(names=["star8_sharp"])
    m = mesh(case.domain, case.size, cleanup=False)
    fixed = np.zeros(len(m.points), bool)
    fixed[: len(m.seeds.points)] = True
    _, q1, _, c1 = reduce_eps(m.points, m.quads, m.region, fixed)
    p2, q2, _, c2 = reduce_eps(m.points * scale, m.quads, m.region, fixed)
    assert c1 == c2 and c1["ep_flip"] + c1["ep_collapse"] > 0
    assert np.array_equal(q1, q2)
    assert check(*compact(p2, q2)) == []
