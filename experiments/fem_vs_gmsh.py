"""L2 error per degree of freedom: quadfront's meshes against Gmsh's all-quad meshes.

    pip install ".[fem,bench]"
    python experiments/fem_vs_gmsh.py [--cases annulus_eccentric,gear_28,...]
                                      [--factors 0.1,0.05,0.025,0.0125] [--json OUT]
                                      [--elements-per-turn N] [--hold-size]

For each held-out domain (``quadfront.bench.suites.heldout``) and each size ``f * d / 2``
(``d`` the larger side of the bounding box), quadfront (``rules``, the defaults) and Gmsh
(``gmsh_quad_mesh``, the subdivision route the benchmarks use, on its own boundary) mesh the
domain; scikit-fem solves the manufactured Poisson problem of examples/poisson_skfem.py with
Q1 elements on each mesh (u given on the whole boundary) and gives the L2 error e and the
degrees of freedom N. Both meshes are validated against the domain (``quadfront.check``).

The comparison at equal N: Gmsh's (log N, log e) points are joined piecewise linearly, and
each quadfront mesh's error is divided by Gmsh's at the same N (only where N lies within the
N of Gmsh's meshes, give or take 5 %). A ratio below 1 means a smaller error for the same
number of unknowns on quadfront's mesh; per domain, the geometric mean of the ratios. Gmsh
keeps every input vertex, so its coarsest meshes stop getting coarser (the same mesh at 0.1
and 0.05 on the eccentric annulus): its first sizes give the bottom of its N range.

"sizes": the part of the ratio the element sizes alone explain. For Q1 and a smooth u the
squared L2 error is about C sum_K area_K h_K^4 |D^2 u|^2 (h_K = sqrt(area_K), at the quad's
centroid), and at a fixed distribution of sizes it falls as 1 / N; so P = N sqrt(sum_K
area_K^3 |D^2 u|^2) compares two meshes at equal N by how their sizes are spread over the
solution's curvature, whatever the element shapes. The column is quadfront's P over Gmsh's
(joined in log N like the errors). Also printed: the rate of each sequence (-2 x the
least-squares slope of log e in log N).
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

import quadfront
from quadfront.bench.gmsh_peer import gmsh_quad_mesh
from quadfront.bench.suites import heldout

ROOT = Path(__file__).resolve().parents[1]


def _poisson():
    spec = importlib.util.spec_from_file_location("poisson_skfem",
                                                  ROOT / "examples/poisson_skfem.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _compact(points: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop the points no quad uses (a Q1 dof there would have an empty row)."""
    used = np.unique(quads)
    new = np.full(len(points), -1, np.int64)
    new[used] = np.arange(len(used))
    return points[used], new[quads]


def _at(n_ref: np.ndarray, e_ref: np.ndarray, n: float) -> float | None:
    """e_ref at n, piecewise linear in log-log through (n_ref, e_ref) (errors at equal n_ref
    averaged); None when n lies outside [min n_ref / 1.05, 1.05 max n_ref]."""
    x, inverse = np.unique(np.log(n_ref), return_inverse=True)
    y = np.bincount(inverse, weights=np.log(e_ref)) / np.bincount(inverse)
    if len(x) < 2 or not x[0] - np.log(1.05) <= np.log(n) <= x[-1] + np.log(1.05):
        return None
    k = int(np.clip(np.searchsorted(x, np.log(n)) - 1, 0, len(x) - 2))
    t = (np.log(n) - x[k]) / (x[k + 1] - x[k])
    return float(np.exp(y[k] + t * (y[k + 1] - y[k])))


def _spread(points: np.ndarray, quads: np.ndarray) -> tuple[float, float]:
    """5th and 95th percentiles of sqrt(area) over the quads (how graded the mesh is)."""
    x = points[quads]
    area = 0.5 * np.abs((x[:, 2, 0] - x[:, 0, 0]) * (x[:, 3, 1] - x[:, 1, 1])
                        - (x[:, 3, 0] - x[:, 1, 0]) * (x[:, 2, 1] - x[:, 0, 1]))
    lo, hi = np.percentile(np.sqrt(area), [5, 95])
    return float(lo), float(hi)


def _size_term(points: np.ndarray, quads: np.ndarray, k: float, dofs: int) -> float:
    """P = N sqrt(sum area^3 |D^2 u|^2) of u = sin(kx) sin(ky) (see the module docstring)."""
    x = points[quads]
    area = 0.5 * np.abs((x[:, 2, 0] - x[:, 0, 0]) * (x[:, 3, 1] - x[:, 1, 1])
                        - (x[:, 3, 0] - x[:, 1, 0]) * (x[:, 2, 1] - x[:, 0, 1]))
    cx, cy = x[..., 0].mean(1), x[..., 1].mean(1)
    d2 = 2 * k ** 4 * ((np.sin(k * cx) * np.sin(k * cy)) ** 2
                       + (np.cos(k * cx) * np.cos(k * cy)) ** 2)
    return float(dofs * np.sqrt(np.sum(area ** 3 * d2)))


def run_case(case, factors: list[float], gmsh_factors: list[float], poisson,
             elements_per_turn: float | None = None, hold_size: bool = False) -> dict:
    from skfem import MeshQuad

    xmin, ymin, xmax, ymax = case.domain.bounds
    span = 0.5 * max(xmax - xmin, ymax - ymin)
    k = poisson.wavenumber(case.domain.bounds)
    rows = {"quadfront": [], "gmsh": []}
    for f in factors:
        size = f * span
        opts = {} if elements_per_turn is None else {"elements_per_turn": elements_per_turn}
        opts["hold_size"] = hold_size
        m = quadfront.mesh(case.domain, size=size, **opts)
        reasons = m.validate()
        s = poisson.solve(m.to_skfem(), k)
        rows["quadfront"].append({"size": size, "valid": not reasons, "dofs": s.dofs,
                                  "quads": s.quads, "l2": s.l2,
                                  "sj_mean": float(m.quality()["sj_mean"]),
                                  "h5_h95": _spread(m.points, m.quads),
                                  "size_term": _size_term(m.points, m.quads, k, s.dofs)})
        print(f"  {case.name} size {size:.4g}: quadfront N {s.dofs} e {s.l2:.3e}",
              file=sys.stderr, flush=True)
    for f in gmsh_factors:
        size = f * span
        points, quads, info = gmsh_quad_mesh(case.domain, size)
        points, quads = _compact(points, quads)
        reasons = quadfront.check(points, quads, case.domain) if info["all_quad"] else ["tris"]
        s = poisson.solve(MeshQuad(points.T.copy(), quads.T.copy()), k)
        rows["gmsh"].append({"size": size, "valid": not reasons, "dofs": s.dofs,
                             "quads": s.quads, "l2": s.l2,
                             "sj_mean": float(quadfront.quality_report(points, quads)["sj_mean"]),
                             "h5_h95": _spread(points, quads),
                             "size_term": _size_term(points, quads, k, s.dofs)})
        print(f"  {case.name} size {size:.4g}: gmsh N {s.dofs} e {s.l2:.3e}",
              file=sys.stderr, flush=True)
    g_n = np.array([r["dofs"] for r in rows["gmsh"]], float)
    g_e = np.array([r["l2"] for r in rows["gmsh"]], float)
    g_p = np.array([r["size_term"] for r in rows["gmsh"]], float)
    for r in rows["quadfront"]:
        peer = _at(g_n, g_e, r["dofs"])
        r["gmsh_l2_at_equal_dofs"] = peer
        r["ratio_at_equal_dofs"] = None if peer is None else r["l2"] / peer
        peer_p = _at(g_n, g_p, r["dofs"])
        r["sizes_ratio"] = None if peer_p is None else r["size_term"] / peer_p
    out = {"case": case.name, "rows": rows}
    for mesher in rows:
        n = [r["dofs"] for r in rows[mesher]]
        e = [r["l2"] for r in rows[mesher]]
        out[f"rate_{mesher}"] = -2.0 * float(np.polyfit(np.log(n), np.log(e), 1)[0])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default="annulus_eccentric,gear_28,disc_4_sectors_core,glyph_amp")
    ap.add_argument("--factors", default="0.1,0.05,0.025,0.0125")
    ap.add_argument("--gmsh-factors", default="0.1,0.05,0.025,0.0125,0.00625",
                    help="Gmsh's sizes (its meshes have about twice quadfront's vertices at "
                         "one size, so its sequence goes one halving further)")
    ap.add_argument("--elements-per-turn", type=float, default=None,
                    help="quadfront's curvature resolution (default: quadfront's default)")
    ap.add_argument("--hold-size", action="store_true", help="quadfront with --hold-size")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    poisson = _poisson()
    factors = [float(v) for v in a.factors.split(",")]
    gmsh_factors = [float(v) for v in a.gmsh_factors.split(",")]
    results = [run_case(c, factors, gmsh_factors, poisson, a.elements_per_turn, a.hold_size)
               for c in heldout(names=a.cases.split(","))]
    print("| domain | mesher | size | N | mean SJ | sqrt(area) 5-95 % | L2 error | "
          "Gmsh L2 at equal N | ratio | sizes |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for res in results:
        for mesher in ("quadfront", "gmsh"):
            for r in res["rows"][mesher]:
                flag = "" if r["valid"] else " (invalid mesh)"
                peer = r.get("gmsh_l2_at_equal_dofs")
                ratio = r.get("ratio_at_equal_dofs")
                sizes = r.get("sizes_ratio")
                lo, hi = r["h5_h95"]
                print(f"| {res['case']} | {mesher}{flag} | {r['size']:.4g} | {r['dofs']} | "
                      f"{r['sj_mean']:.3f} | {lo:.3g}-{hi:.3g} ({hi / lo:.2f}x) | "
                      f"{r['l2']:.3e} | {'-' if peer is None else f'{peer:.3e}'} | "
                      f"{'-' if ratio is None else f'{ratio:.2f}'} | "
                      f"{'-' if sizes is None else f'{sizes:.2f}'} |")
    print("\n| domain | rate quadfront | rate Gmsh | ratio at equal N (geometric mean) |")
    print("|---|---:|---:|---:|")
    for res in results:
        ratios = [r["ratio_at_equal_dofs"] for r in res["rows"]["quadfront"]
                  if r["ratio_at_equal_dofs"] is not None]
        res["ratio"] = float(np.exp(np.mean(np.log(ratios)))) if ratios else None
        shown = "-" if res["ratio"] is None else f"{res['ratio']:.2f} ({len(ratios)} meshes)"
        print(f"| {res['case']} | {res['rate_quadfront']:.2f} | {res['rate_gmsh']:.2f} | "
              f"{shown} |")
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
