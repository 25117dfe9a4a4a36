"""Straight into a solver: ``Mesh.to_skfem`` (tags, subdomains) and the Poisson example, whose
L2 error must fall at the optimal rate of bilinear quads (h^2)."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point, box

import quadfront
from quadfront.errors import QuadfrontError

skfem = pytest.importorskip("skfem")

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("poisson_skfem", ROOT / "examples/poisson_skfem.py")
poisson = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = poisson  # its dataclass looks its module up
spec.loader.exec_module(poisson)

HOLES = ((1.0, 1.5, 0.5), (3.0, 1.5, 0.4))  # centre x, y, radius


def plate_with_two_holes():
    dom = box(0, 0, 4, 3)
    for x, y, r in HOLES:
        dom = dom.difference(Point(x, y).buffer(r, 32))
    return dom


def checked(domain, size: float) -> quadfront.Mesh:
    m = quadfront.mesh(domain, size=size)
    assert m.validate() == []
    return m


def midpoints(sk, facets: np.ndarray) -> np.ndarray:
    return sk.p[:, sk.facets[:, facets]].mean(axis=1).T


def test_boundaries_name_every_ring() -> None:
    m = checked(plate_with_two_holes(), 0.2)
    sk = m.to_skfem()
    assert isinstance(sk, skfem.MeshQuad)
    np.testing.assert_array_equal(sk.p.T, m.points)
    np.testing.assert_array_equal(sk.t.T, m.quads)
    assert set(sk.boundaries) == {"outer", "hole0", "hole1"}
    tagged = np.concatenate(list(sk.boundaries.values()))
    assert len(np.unique(tagged)) == len(tagged)
    np.testing.assert_array_equal(np.sort(tagged), np.sort(sk.boundary_facets()))
    size = m.info["size"]
    for j, (x, y, r) in enumerate(HOLES):
        d = np.hypot(*(midpoints(sk, sk.boundaries[f"hole{j}"]) - [x, y]).T)
        assert len(d) and np.all(np.abs(d - r) < 0.1 * size), j
    mid = midpoints(sk, sk.boundaries["outer"])
    on_box = np.minimum.reduce([mid[:, 0], 4 - mid[:, 0], mid[:, 1], 3 - mid[:, 1]])
    assert np.all(on_box < 1e-9)
    assert set(sk.subdomains) == {"region0"} and len(sk.subdomains["region0"]) == len(m.quads)


def test_shared_curves_are_interior_facets_between_their_regions() -> None:
    m = checked(quadfront.examples.path("two_regions"), 0.1)
    sk = m.to_skfem()
    assert set(sk.boundaries) == {"outer", "shared0_1"}
    assert set(sk.subdomains) == {"region0", "region1"}
    for r in (0, 1):
        np.testing.assert_array_equal(sk.subdomains[f"region{r}"], np.flatnonzero(m.region == r))
    shared = sk.boundaries["shared0_1"]
    assert len(shared)
    sides = sk.f2t[:, shared]
    assert np.all(sides[1] >= 0)  # interior facets
    np.testing.assert_array_equal(np.sort(m.region[sides], axis=0),
                                  np.tile([[0], [1]], len(shared)))
    # every facet between the two regions is tagged, and no other
    inner = np.flatnonzero(sk.f2t[1] >= 0)
    between = inner[m.region[sk.f2t[0, inner]] != m.region[sk.f2t[1, inner]]]
    np.testing.assert_array_equal(np.sort(shared), between)
    np.testing.assert_array_equal(np.sort(sk.boundaries["outer"]), sk.boundary_facets())


def test_without_scikit_fem_one_line_error(monkeypatch) -> None:
    m = checked(box(0, 0, 1, 1), 0.25)
    monkeypatch.setitem(sys.modules, "skfem", None)
    with pytest.raises(QuadfrontError, match=r"^to_skfem needs scikit-fem: pip install"):
        m.to_skfem()


def test_poisson_converges_at_the_optimal_rate() -> None:
    """Q1 on quadfront meshes of an annulus, sizes halving: L2 error ~ h^2."""
    rows = poisson.convergence("annulus", [0.1, 0.05, 0.025])
    errors = [r.l2 for r in rows]
    assert errors[0] > errors[1] > errors[2]
    assert rows[0].dofs < rows[1].dofs < rows[2].dofs
    assert poisson.fitted_rate(rows) >= 1.8
    in_h, in_n = poisson.rates(rows)
    assert min(in_h) >= 1.6 and min(in_n) >= 1.6


def test_poisson_rate_sees_a_missing_boundary_tag() -> None:
    """The rate check can fail: leave the hole out of the Dirichlet facets (a wrong, natural
    condition there) and the error stops falling like h^2."""
    rates = []
    for use_hole in (True, False):
        rows = []
        for size in (0.1, 0.05, 0.025):
            m = checked(poisson.domain("annulus"), size)
            sk = m.to_skfem()
            facets = poisson.dirichlet_facets(sk) if use_hole else sk.boundaries["outer"]
            rows.append(poisson.solve(sk, poisson.wavenumber(m.domain.bounds), facets))
        rates.append(poisson.fitted_rate(rows))
    assert rates[0] >= 1.8 and rates[1] < 1.0
