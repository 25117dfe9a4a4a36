"""Stress concentration at a hole in a plate, solved by CalculiX on quadfront's (and Gmsh's)
meshes: the sizing check of issue 22.

A 10 x 10 plate with a central hole of diameter 1 (d/W = 0.1), plane stress, uniform tension
sigma = 1 on the sides x = -5 and x = +5 (consistent nodal forces), rigid motion removed at two
side nodes (their reactions vanish). quadfront writes the mesh as ``.inp`` (CPS4R, node sets
NS_HOLE / NS_OUTER), this script appends the material, the loads and the step, and ``ccx``
solves it. SCF = the largest nodal sigma_xx on the hole (CalculiX's nodal stresses in the
``.frd``: the elements' values extrapolated and averaged) over the applied stress; Peterson /
Howland give 3.03 for d/W = 0.1 (gross section).

    python experiments/plate_hole_ccx.py                 # the table of docs/benchmarks.md
    python experiments/plate_hole_ccx.py --only field    # one group: defaults, turn, field, gmsh

Needs ``ccx`` on the PATH (Debian: ``apt-get install calculix-ccx``); Gmsh for the Gmsh rows.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely

import quadfront

REFERENCE = 3.03
HALF = 5.0          # the plate is [-5, 5]^2
RADIUS = 0.5
HOLE_POINTS = 512   # the hole's outline as Gmsh keeps it


def plate() -> shapely.Polygon:
    hole = shapely.Point(0.0, 0.0).buffer(RADIUS, quad_segs=HOLE_POINTS // 4)
    return shapely.box(-HALF, -HALF, HALF, HALF).difference(hole)


def hole_field(h_min: float, h_max: float, dist_max: float) -> dict:
    """A distance field: h_min on the hole, h_max from dist_max beyond it."""
    return {"type": "distance", "points": [[0.0, 0.0]], "h_min": h_min, "h_max": h_max,
            "dist_min": RADIUS, "dist_max": RADIUS + dist_max}


BC = "both"


def analysis(points: np.ndarray, edges: np.ndarray) -> str:
    """The cards after the mesh: material, section, loads on the sides x = -+5, the step."""
    tol = 1e-9 * HALF
    lines = ["*Material, name=STEEL", "*Elastic", "210000.0, 0.3",
             "*Solid Section, elset=EALL, material=STEEL", "1.0"]
    force = np.zeros(len(points))
    for side in ((-1.0, 1.0) if BC == "both" else (1.0,)):
        on = np.all(np.abs(points[edges, 0] - side * HALF) < tol, axis=1)
        for a, b in edges[on]:
            half = 0.5 * abs(points[b, 1] - points[a, 1])
            force[[a, b]] += side * half
    left = np.flatnonzero(np.abs(points[:, 0] + HALF) < tol)
    right = np.flatnonzero(np.abs(points[:, 0] - HALF) < tol)
    fix = left[np.argmin(np.abs(points[left, 1]))] + 1
    roll = right[np.argmin(np.abs(points[right, 1]))] + 1
    if BC == "both":
        lines += ["*Boundary", f"{fix}, 1, 2", f"{roll}, 2, 2"]
    else:
        lines += ["*Boundary", *[f"{i + 1}, 1, 1" for i in left.tolist()], f"{fix}, 2, 2"]
    lines += ["*Step", "*Static", "*Cload"]
    lines += [f"{i + 1}, 1, {f!r}" for i, f in enumerate(force.tolist()) if f != 0.0]
    lines += ["*Node file", "U", "*El file", "S", "*End step"]
    return "\n".join(lines) + "\n"


def nodal_sxx(frd: Path) -> dict[int, float]:
    """Nodal sigma_xx of the STRESS block of a CalculiX .frd (fixed-width records)."""
    out: dict[int, float] = {}
    block = False
    for line in frd.read_text().splitlines():
        if line.startswith(" -4") and "STRESS" in line:
            block = True
        elif block and line.startswith(" -3"):
            break
        elif block and line.startswith(" -1"):
            out[int(line[3:13])] = float(line[13:25])
    return out


def solve(points: np.ndarray, quads: np.ndarray, write) -> float:
    """The SCF from ccx on the mesh that ``write(path)`` writes as .inp."""
    from quadfront.topology import boundary_edges

    edges = boundary_edges(quads)
    with tempfile.TemporaryDirectory() as tmp:
        inp = Path(tmp) / "plate.inp"
        write(inp)
        with inp.open("a") as f:
            f.write(analysis(points, edges))
        subprocess.run(["ccx", "-i", str(inp.with_suffix(""))], cwd=tmp, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        sxx = nodal_sxx(inp.with_suffix(".frd"))
    ends = np.unique(edges)
    on_hole = ends[np.hypot(points[ends, 0], points[ends, 1]) < 2 * RADIUS]
    return max(sxx[i + 1] for i in on_hole.tolist())


def quadfront_row(label: str, **kw) -> tuple:
    t = time.perf_counter()
    m = quadfront.mesh(plate(), **kw)
    wall = time.perf_counter() - t
    assert m.validate() == []
    hole = int((m.boundary_tag == "hole").sum())
    scf = solve(m.points, m.quads, m.write)
    return label, len(m.points), len(m.quads), hole, m.quality()["sj_mean"], wall, scf


def gmsh_row(size: float) -> tuple:
    from quadfront.bench.gmsh_peer import gmsh_quad_mesh
    from quadfront.io import write

    dom = quadfront.load(plate())
    points, quads, _ = gmsh_quad_mesh(dom, size)
    from quadfront.quality import report
    from quadfront.topology import boundary_edges

    edges = boundary_edges(quads)
    mid = 0.5 * (points[edges[:, 0]] + points[edges[:, 1]])
    hole = int((np.hypot(mid[:, 0], mid[:, 1]) < 2 * RADIUS).sum())
    scf = solve(points, quads, lambda p: write(p, points, quads, boundary_edges=edges))
    return f"Gmsh --size {size:g}", len(points), len(quads), hole, report(points, quads)[
        "sj_mean"], float("nan"), scf


GROUPS = {
    "defaults": [(f"--size {h:g}", {"size": h}) for h in (0.25, 0.125, 0.0625)],
    "turn": [(f"--size 0.25 --elements-per-turn {n}", {"size": 0.25, "elements_per_turn": n})
             for n in (100, 150, 200, 300)],
    "field": [(f"--size-field: h_min {a:g} on the hole, h_max 0.25 at {d:g} beyond",
               {"size": hole_field(a, 0.25, d)})
              for a, d in ((0.02, 2.0), (0.015, 2.0), (0.012, 2.0), (0.008, 2.0))],
    "keep": [("--size 0.25 --keep-vertices", {"size": 0.25, "keep_vertices": True})],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=[*GROUPS, "gmsh"], help="one group of rows")
    args = ap.parse_args()
    if shutil.which("ccx") is None:
        raise SystemExit("ccx not found: apt-get install calculix-ccx")
    print(f"{'sizing':58s} {'nodes':>7s} {'quads':>7s} {'hole':>5s} {'SJ':>6s} {'time':>6s} "
          f"{'SCF':>6s} {'error':>7s}")
    rows = []
    for group, cases in GROUPS.items():
        if args.only in (None, group):
            rows += [quadfront_row(label, **kw) for label, kw in cases]
    if args.only in (None, "gmsh"):
        rows += [gmsh_row(h) for h in (0.25, 0.125, 0.0625)]
    for label, nodes, quads, hole, sj, wall, scf in rows:
        print(f"{label:58s} {nodes:7d} {quads:7d} {hole:5d} {sj:6.3f} {wall:6.2f} {scf:6.3f} "
              f"{100 * (scf / REFERENCE - 1):+6.1f}%")


if __name__ == "__main__":
    main()
