"""Poisson's equation on quadfront meshes with scikit-fem: L2 error and convergence rate.

    pip install ".[fem]"            # scikit-fem
    python examples/poisson_skfem.py [--domain annulus|gear|plate] [--sizes 0.1 0.05 0.025 0.0125]

Solves -lap u = f with the manufactured solution u = sin(k x) sin(k y) (f = 2 k^2 u, u given on
every boundary ring through the mesh's facet tags) with bilinear quads (Q1) on meshes of
halving size, and prints the L2 error per mesh and the observed rate between successive
meshes, in the element size h = sqrt(area / quads) and in the degrees of freedom N
(rate = -2 d log e / d log N). Q1 elements converge as h^2 in L2.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import Point, box

import quadfront


def domain(name: str):
    """The example domains: an annulus, the shipped gear, a plate with a hole."""
    if name == "annulus":
        return Point(0, 0).buffer(1.0, 64).difference(Point(0, 0).buffer(0.5, 64))
    if name == "gear":
        return quadfront.examples.path("gear")
    if name == "plate":
        return box(0, 0, 10, 10).difference(Point(5, 5).buffer(0.5, 64))
    raise SystemExit(f"unknown domain {name!r} (annulus, gear, plate)")


def wavenumber(bounds) -> float:
    """k of the manufactured solution: about one and a half waves across the domain."""
    xmin, ymin, xmax, ymax = bounds
    return 3.0 * math.pi / max(xmax - xmin, ymax - ymin)


@dataclass
class Solve:
    quads: int
    dofs: int
    h: float
    l2: float


def solve(sk_mesh, k: float, dirichlet=None) -> Solve:
    """Solve the manufactured problem on a scikit-fem MeshQuad; ``dirichlet`` are the facets
    with u given (default: every boundary facet)."""
    from skfem import Basis, BilinearForm, ElementQuad1, Functional, LinearForm, asm, condense
    from skfem import solve as skfem_solve
    from skfem.helpers import dot, grad

    def exact(x):
        return np.sin(k * x[0]) * np.sin(k * x[1])

    @BilinearForm
    def laplace(u, v, _):
        return dot(grad(u), grad(v))

    @LinearForm
    def load(v, w):
        return 2.0 * k * k * exact(w.x) * v

    @Functional
    def error2(w):
        return (w["uh"] - exact(w.x)) ** 2

    @Functional
    def area(w):
        return 1.0 + 0.0 * w.x[0]

    basis = Basis(sk_mesh, ElementQuad1(), intorder=4)
    facets = sk_mesh.boundary_facets() if dirichlet is None else dirichlet
    fixed = basis.get_dofs(facets).flatten()
    x = np.zeros(basis.N)
    x[fixed] = exact(sk_mesh.p[:, fixed])
    uh = skfem_solve(*condense(asm(laplace, basis), asm(load, basis), x=x, D=fixed))
    l2 = math.sqrt(error2.assemble(basis, uh=basis.interpolate(uh)))
    h = math.sqrt(area.assemble(basis) / sk_mesh.nelements)
    return Solve(int(sk_mesh.nelements), int(basis.N), h, l2)


def dirichlet_facets(sk_mesh) -> np.ndarray:
    """The facets of every boundary ring, from the tags ``to_skfem`` set (outer, hole{j})."""
    names = [n for n in sk_mesh.boundaries if n == "outer" or n.startswith("hole")]
    return np.unique(np.concatenate([sk_mesh.boundaries[n] for n in names]))


def convergence(name: str, sizes: list[float], policy: str = "rules") -> list[Solve]:
    """Mesh domain ``name`` at each size (validated) and solve on each mesh."""
    rows = []
    for size in sizes:
        m = quadfront.mesh(domain(name), size=size, policy=policy)
        reasons = m.validate()
        if reasons:
            raise SystemExit(f"invalid mesh at size {size}: {reasons[0]}")
        sk = m.to_skfem()
        rows.append(solve(sk, wavenumber(m.domain.bounds), dirichlet_facets(sk)))
    return rows


def rates(rows: list[Solve]) -> tuple[list[float], list[float]]:
    """Observed L2 rates between successive rows: in h, and in N (-2 d log e / d log N)."""
    in_h = [math.log(a.l2 / b.l2) / math.log(a.h / b.h) for a, b in zip(rows, rows[1:])]
    in_n = [-2.0 * math.log(a.l2 / b.l2) / math.log(a.dofs / b.dofs)
            for a, b in zip(rows, rows[1:])]
    return in_h, in_n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", default="annulus", help="annulus, gear or plate")
    ap.add_argument("--sizes", type=float, nargs="+", default=None,
                    help="element sizes (default: 0.1 0.05 0.025 0.0125 times the domain's "
                         "diameter / 2)")
    ap.add_argument("--policy", default="rules")
    a = ap.parse_args()
    if a.sizes is None:
        xmin, ymin, xmax, ymax = quadfront.load(domain(a.domain)).bounds
        span = 0.5 * max(xmax - xmin, ymax - ymin)
        a.sizes = [f * span for f in (0.1, 0.05, 0.025, 0.0125)]
    rows = convergence(a.domain, a.sizes, a.policy)
    in_h, in_n = rates(rows)
    print(f"{a.domain}: -lap u = f, u = sin(kx) sin(ky), Q1 elements (scikit-fem)")
    print(f"{'size':>8} {'quads':>7} {'dofs':>7} {'h':>8} {'L2 error':>10} {'rate h':>7} "
          f"{'rate N':>7}")
    for i, (size, r) in enumerate(zip(a.sizes, rows)):
        rh = f"{in_h[i - 1]:7.2f}" if i else " " * 7
        rn = f"{in_n[i - 1]:7.2f}" if i else " " * 7
        print(f"{size:8.4g} {r.quads:7d} {r.dofs:7d} {r.h:8.4f} {r.l2:10.3e} {rh} {rn}")
    print(f"rate over the sequence (least squares in N): {fitted_rate(rows):.2f}")


def fitted_rate(rows: list[Solve]) -> float:
    """The L2 rate in h of the least-squares line through (log N, log e): -2 x its slope."""
    slope = np.polyfit(np.log([r.dofs for r in rows]), np.log([r.l2 for r in rows]), 1)[0]
    return -2.0 * float(slope)


if __name__ == "__main__":
    main()
