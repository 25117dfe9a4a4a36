"""The paper's benchmark: its five domains rebuilt from open data, and ``quadfront bench paper``.

The paper (Table 2, Figs. 1a and 8-11) meshes five domains: a random curve, the CMU logo in a
box, a knee-joint cross-section of four regions, a three-element airfoil in a box and the map
of Lake Superior. Its inputs are not published and this package downloads nothing, so each is
rebuilt here in code, deterministically (fixed seeds), with the same challenges:

========  ==================================================================================
curve     a random polygon made the paper's way (`random_curve`)
cmu_logo  a rectangle minus the outline of the text "CMU" (exterior domain; `cmu_logo`)
knee      femur, femoral cartilage, tibial cartilage, tibia: four regions sharing curves
          (`knee_joint`)
airfoil   slat, main element and flap in a box (`airfoil`, from `suites`)
lake      a fractal lake outline, unevenly digitised, with 14 islands of very different
          sizes (`lake`)
========  ==================================================================================

`run` meshes each domain with every available quadfront policy and with Gmsh's all-quad routes
(same domain, same size, one run), validates every mesh and measures the paper's Table 2
columns plus ``R_fin``; `table_text` and `table_markdown` print them, `write_figures` draws
the mesh of one policy per domain with its extraordinary points and zooms on the hardest
places. ``quadfront bench paper --help`` lists the options.
"""

from __future__ import annotations

import math
import os
import platform
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Point, Polygon, box
from shapely.geometry.base import BaseGeometry
from shapely.ops import polygonize

from quadfront.bench.runner import error_text, gmsh_reasons, run_tasks
from quadfront.bench.suites import Case, glyphs, three_element_airfoil
from quadfront.bench.tables import fmt, pct, table
from quadfront.domain import Domain, load, min_corner_angle
from quadfront.shapes import paper_polygon

__all__ = [
    "KNEE_REGIONS",
    "PAPER_DOMAINS",
    "PaperDomain",
    "PaperTask",
    "airfoil",
    "available_policies",
    "cmu_logo",
    "hardest_windows",
    "knee_joint",
    "lake",
    "paper_cases",
    "random_curve",
    "run",
    "run_paper_task",
    "table_markdown",
    "table_text",
    "write_figures",
]

PAPER_SEED = 2023
"""First word of every generator seed here (the paper's year), so the domains are fixed."""

# --------------------------------------------------------------------------- the five domains

CURVE_N = 16
CURVE_SEED = 736
"""`random_curve`'s polygon: 16 points, seed 736 (see its docstring for how it was chosen)."""


def random_curve(seed: int = CURVE_SEED, n: int = CURVE_N) -> Domain:
    """The paper's "curve" (Fig. 1a): ``n`` random points in the unit square joined in order.

    Made exactly as the paper makes its training boundaries, by
    `quadfront.shapes.paper_polygon` (a point whose segment would cross an earlier one is
    re-drawn), from the generator ``default_rng([PAPER_SEED, n, seed])``; not smoothed.
    Random polygons are often degenerate (sub-degree slivers, necks thinner than an element),
    so the seed was picked, not smoothed away: of seeds 0..1499 for ``n = 16``, 13 give a
    polygon whose sharpest corner is at least 20 degrees, whose area is at least 0.25 and
    that stays one piece when shrunk by 0.015 (no neck narrower than 0.03); seed 736 has the
    largest sharpest corner of those (43 degrees). `curve_is_reasonable` checks this.
    """
    return load(paper_polygon(np.random.default_rng([PAPER_SEED, n, seed]), n))


def curve_is_reasonable(domain: Domain, min_angle: float = 20.0, neck: float = 0.015,
                        min_area: float = 0.25) -> bool:
    """The acceptance test `random_curve`'s seed was chosen by (one region, no holes)."""
    poly = domain.to_shapely()
    shrunk = poly.buffer(-neck)
    return (len(domain.regions) == 1 and not domain.regions[0].holes
            and min_corner_angle(domain) >= min_angle and poly.area >= min_area
            and shrunk.geom_type == "Polygon" and not shrunk.is_empty)


def cmu_logo(text: str = "CMU", margin: float = 0.2, resolution: float = 0.01) -> Domain:
    """The paper's Fig. 8: a rectangle minus the outline of ``text`` (an exterior domain).

    The letters are DejaVu Sans (shipped with matplotlib; `suites.glyphs`, font size 1, so
    "CMU" is 2.15 x 0.76), their Bezier outlines flattened to chords of about
    ``resolution``; the box leaves ``margin`` around them. Sharp corners (the M's notches,
    the C's cut ends) and narrow gaps between letters are the challenge. Letter counters
    (an O's inside) would become separate regions.
    """
    letters = glyphs(text, resolution=resolution).to_shapely()
    x0, y0, x1, y1 = letters.bounds
    frame = box(x0 - margin, y0 - margin, x1 + margin, y1 + margin)
    return load(frame.difference(letters))


KNEE_REGIONS = ("femur", "femoral cartilage", "tibial cartilage", "tibia")
"""Region names of `knee_joint`, in region order."""

_ARC_SEGMENTS = 16  # shapely buffer segments per quarter circle
_KNEE_GRID = 1e-6  # snap-rounding grid of the knee's linework (the knee is ~2 x 3)
_KNEE_SIMPLIFY = 2e-4  # drops the near-duplicate vertices shapely's buffers leave


def _rounded(geom: BaseGeometry, radius: float) -> BaseGeometry:
    """``geom`` with concave and convex corners rounded to ``radius`` (closing, then opening)."""
    q = _ARC_SEGMENTS
    return geom.buffer(radius, quad_segs=q).buffer(-2 * radius, quad_segs=q).buffer(
        radius, quad_segs=q)


def knee_joint(cartilage: tuple[float, float] = (0.065, 0.06)) -> Domain:
    """The paper's Fig. 9: a knee-joint cross-section of four regions sharing curves exactly.

    Regions, in order (`KNEE_REGIONS`): femur (shaft and two condyles), femoral cartilage (a
    layer ``cartilage[0]`` thick round the condyles and the intercondylar notch), tibial
    cartilage (a layer ``cartilage[1]`` thick on the plateau, pressed into the femoral one:
    the two cartilages share their contact curves) and tibia (plateau with two shallow bowls,
    shaft). Shared curves: femur / femoral cartilage, femoral / tibial cartilage (two contact
    arcs), tibial cartilage / tibia. Bones are about 1.8 wide and 1.45 tall each.

    Built with shapely: buffered, rounded unions of discs and boxes (simplified to drop the
    near-duplicate vertices buffers leave), cartilage as a buffer ring minus its bone, cut
    square to the bone surface. Then the boundaries of the four pieces are noded together
    with snap rounding (``grid_size`` 1e-6) and polygonised, so each region is one face of
    one noded linework and adjacent regions carry identical polylines on every shared curve.
    """
    t_femoral, t_tibial = cartilage
    q = _ARC_SEGMENTS
    condyles = [Point(-0.46, 0.40).buffer(0.38, quad_segs=q),
                Point(0.46, 0.38).buffer(0.36, quad_segs=q)]
    femur = shapely.union_all([
        *condyles,
        Polygon([(-0.84, 0.40), (0.82, 0.38), (0.36, 1.05), (-0.36, 1.05)]),
        box(-0.36, 0.6, 0.36, 1.8),
    ])
    femur = shapely.simplify(_rounded(femur, 0.12).intersection(box(-2, -2, 2, 1.5)),
                             _KNEE_SIMPLIFY)
    tibia = shapely.union_all([
        box(-0.92, -0.50, 0.92, -0.05),
        Polygon([(-0.92, -0.3), (0.92, -0.3), (0.42, -0.85), (-0.42, -0.85)]),
        box(-0.42, -1.6, 0.42, -0.6),
    ])
    bowls = [Point(-0.46, 0.71).buffer(0.80, quad_segs=2 * q),
             Point(0.46, 1.11).buffer(1.20, quad_segs=2 * q)]
    tibia = shapely.simplify(
        _rounded(tibia.difference(shapely.union_all(bowls)), 0.05).intersection(
            box(-2, -1.45, 2, 2)), _KNEE_SIMPLIFY)
    femoral = shapely.simplify(femur.buffer(t_femoral, quad_segs=q), _KNEE_SIMPLIFY)
    femoral = femoral.difference(femur).intersection(box(-2, -2, 2, 0.39))
    tibial = shapely.simplify(tibia.buffer(t_tibial, quad_segs=q), _KNEE_SIMPLIFY)
    tibial = tibial.difference(tibia).intersection(box(-0.8, -0.3, 0.8, 2)).difference(femoral)
    pieces = [femur, femoral, tibial, tibia]
    lines = shapely.union_all([p.boundary for p in pieces], grid_size=_KNEE_GRID)
    faces = list(polygonize(lines))
    regions = []
    for name, piece in zip(KNEE_REGIONS, pieces):
        mine = [f for f in faces if piece.contains(f.representative_point())]
        if len(mine) != 1 or abs(mine[0].area - piece.area) > 1e-4 * piece.area:
            raise RuntimeError(f"knee_joint: the {name} is not one face of the linework")
        regions.append(mine[0])
    return load(regions_as_rings(regions))


def regions_as_rings(polys: Sequence[Polygon]) -> list[list[np.ndarray]]:
    """Shapely polygons as `load`'s coordinate lists: one region each, exterior then holes."""
    return [[np.asarray(p.exterior.coords)[:-1], *(np.asarray(h.coords)[:-1] for h in p.interiors)]
            for p in polys]


def airfoil() -> Domain:
    """The paper's Fig. 10: slat, main element and deflected flap cut out of a box.

    `suites.three_element_airfoil` (NACA 4412 slat and flap, 2412 main element, sharp
    trailing edges; box 2.6 x 1.6). The paper also adds two boundary layers on the airfoil;
    the benchmark measures them separately (`PaperDomain.layers`).
    """
    return three_element_airfoil()


LAKE_SEED = 5


def _radial_noise(rng: np.random.Generator, t: np.ndarray, modes: int, roughness: float,
                  amplitude: float) -> np.ndarray:
    """exp of a random Fourier series in ``t``, mode k of amplitude ~ ``k ** -roughness``."""
    k = np.arange(1, modes + 1)
    amp = amplitude * k ** (-roughness) * rng.standard_normal(modes)
    phase = rng.uniform(0.0, 2.0 * np.pi, modes)
    return np.exp((amp[:, None] * np.cos(k[:, None] * t[None, :] + phase[:, None])).sum(axis=0))


def lake(seed: int = LAKE_SEED, vertices: int = 500, islands: int = 14,
         radii: tuple[float, float] = (0.02, 0.3), roughness: float = 1.5,
         amplitude: float = 0.32) -> Domain:
    """The paper's Fig. 11 (Lake Superior): a fractal lake with islands of very different sizes.

    The shore is an ellipse 4.4 x 1.8 scaled radially by fractal noise (150 modes, amplitude
    ~ ``k ** -roughness``), digitised with ``vertices`` points whose spacing varies ninefold
    along the shore (the unbalanced seeds of a traced map: dense and sparse stretches). The
    ``islands`` islands are noisy blobs of radius log-uniform in ``radii`` (areas differ by
    more than 100x); the largest is stretched and turned, like Isle Royale. Islands stay 0.1
    inside the shore and 0.07 apart. Generator ``default_rng([PAPER_SEED, seed])``.
    """
    rng = np.random.default_rng([PAPER_SEED, seed])
    density = np.exp(1.1 * np.sin(4.0 * np.pi * np.arange(vertices) / vertices
                                  + rng.uniform(0.0, 2.0 * np.pi)))
    t = 2.0 * np.pi * np.concatenate([[0.0], np.cumsum(density)[:-1]]) / density.sum()
    r = _radial_noise(rng, t, 150, roughness, amplitude)
    shore = np.column_stack([2.2 * r * np.cos(t), 0.9 * r * np.sin(t)])
    water = Polygon(shore)
    inner = water.buffer(-0.1)
    x0, y0, x1, y1 = inner.bounds
    sizes = np.sort(np.exp(rng.uniform(math.log(radii[0]), math.log(radii[1]), islands)))[::-1]
    isles: list[Polygon] = []
    for k, radius in enumerate(sizes):
        for _ in range(5000):
            m = max(20, int(250 * radius))
            s = 2.0 * np.pi * np.arange(m) / m
            rr = radius * _radial_noise(rng, s, min(16, m // 3), roughness + 0.1, 0.3)
            ring = np.column_stack([rr * np.cos(s), rr * np.sin(s)])
            if k == 0:  # the big one: long and turned
                c, sn = math.cos(0.44), math.sin(0.44)
                ring = np.column_stack([2.5 * ring[:, 0], ring[:, 1]]) @ np.array([[c, sn],
                                                                                  [-sn, c]])
            isle = Polygon(ring + rng.uniform((x0, y0), (x1, y1)))
            if isle.is_valid and inner.contains(isle) and all(
                    isle.distance(other) >= 0.07 for other in isles):
                isles.append(isle)
                break
    return load([shore, *(np.asarray(i.exterior.coords)[:-1] for i in isles)])


@dataclass(frozen=True)
class PaperDomain:
    """One of the paper's domains: how to build it and the benchmark's settings for it."""

    name: str
    title: str
    """As in the paper's Table 2."""
    build: Callable[[], Domain]
    size: float
    """Default element size (domain units): a few thousand quads at most."""
    layers: int = 0
    """Boundary layers on the holes also measured for quadfront (the paper's airfoil: 2)."""
    color: str | None = None
    """Face colouring of the figure (``"region"`` for the knee's four regions)."""

    def case(self, size_factor: float = 1.0) -> Case:
        return Case(self.name, self.build(), self.size * size_factor, ("paper",))


PAPER_DOMAINS: tuple[PaperDomain, ...] = (
    PaperDomain("curve", "Curve", random_curve, 0.019),
    PaperDomain("cmu_logo", "CMU Logo", cmu_logo, 0.05),
    PaperDomain("knee", "Knee Joint", knee_joint, 0.045, color="region"),
    PaperDomain("airfoil", "Air Foil", airfoil, 0.04, layers=2),
    PaperDomain("lake", "Lake Superior", lake, 0.08),
)
"""The five domains, in the paper's order. The sizes give about 1.3k-3.6k quads with the
rules policy (the paper's meshes have 1.1k-11.6k elements)."""


def paper_domain(name: str) -> PaperDomain:
    for spec in PAPER_DOMAINS:
        if spec.name == name:
            return spec
    raise ValueError(f"no paper domain named {name!r} "
                     f"(choose from {', '.join(s.name for s in PAPER_DOMAINS)})")


def paper_cases(size_factor: float = 1.0, names: Sequence[str] | None = None) -> list[Case]:
    """The paper's domains as benchmark cases (sizes times ``size_factor``), in paper order."""
    specs = PAPER_DOMAINS if names is None else [paper_domain(n) for n in names]
    return [spec.case(size_factor) for spec in specs]


# --------------------------------------------------------------------------- the benchmark

GMSH_ROUTES = ("subdivision", "recombine")
"""Gmsh routes tried by default; the best valid all-quad one (by R_fin) is reported. The
quasi-structured route (Algorithm 11) is opt-in: it ran past 120 s on four of the five
domains here."""
GMSH_BOUNDARIES = ("domain", "seeds")
"""``domain``: Gmsh discretises the domain itself (every input vertex is a Gmsh point);
``seeds``: Gmsh is given quadfront's boundary seeds, so both mesh the same polygon."""
QUADFRONT_TIMEOUT_S = 300.0


@dataclass(frozen=True)
class PaperTask:
    """One mesher on one paper domain (a task for `runner.run_tasks` with `run_paper_task`)."""

    case: Case
    mesher: str
    """``"quadfront"`` or ``"gmsh"``."""
    policy: str = "rules"
    route: str = "subdivision"
    boundary: str = "domain"
    layers: int = 0
    gmsh_timeout: float = 120.0

    @property
    def time_limit(self) -> float | None:
        """Wall-clock limit for the worker: Gmsh's own timeout plus a margin (quadfront: the
        runner's ``timeout``)."""
        return self.gmsh_timeout + 30.0 if self.mesher == "gmsh" else None


def run_paper_task(task: PaperTask) -> dict[str, Any]:
    """Mesh, validate and measure one task; a record (``_mesh``: quadfront's arrays)."""
    if task.mesher == "gmsh":
        return _run_gmsh(task)
    return _run_quadfront(task)


def _run_quadfront(task: PaperTask) -> dict[str, Any]:
    from quadfront.meshing import mesh

    case = task.case
    rec: dict[str, Any] = {"mesher": "quadfront", "policy": task.policy, "valid": False,
                           "error": None}
    t0 = time.perf_counter()
    try:
        m = mesh(case.domain, case.size, policy=task.policy, validate=False)
        rec["wall_s"] = time.perf_counter() - t0
        rec.update(m.quality())
        rec["fallbacks"] = {str(k): int(v) for k, v in m.info.get("fallbacks", {}).items()}
        rec["fallbacks_total"] = int(m.info.get("fallbacks_total", 0))
        rec["type_counts"] = {str(k): int(v) for k, v in m.info.get("type_counts", {}).items()}
        reasons = m.validate()
        rec["valid"] = not reasons
        rec["reasons"] = reasons[:3]
        rec["_mesh"] = {"points": m.points, "quads": m.quads, "region": m.region}
    except Exception as exc:  # noqa: BLE001 - a failing mesh is a result, not a crash
        rec["error"] = error_text(exc)
        rec["wall_s"] = time.perf_counter() - t0
        return rec
    if task.layers:
        rec["layers"] = _layers_record(task)
    return rec


def _layers_record(task: PaperTask) -> dict[str, Any]:
    """The paper's airfoil footnote: the same mesh with boundary layers on the holes."""
    from quadfront.meshing import mesh

    out: dict[str, Any] = {"n": task.layers, "on": "holes", "valid": False, "error": None}
    try:
        m = mesh(task.case.domain, task.case.size, policy=task.policy, validate=False,
                 boundary_layers=task.layers, bl_on="holes")
        q = m.quality()
        reasons = m.validate()
        out.update(valid=not reasons, reasons=reasons[:3], quads=q["quads"],
                   aspect_worst=q["aspect_worst"], sj_worst=q["sj_worst"],
                   first_height=m.info.get("layer_first_height"),
                   growth=m.info.get("layer_growth"), time_s=m.info.get("time_s"))
    except Exception as exc:  # noqa: BLE001
        out["error"] = error_text(exc)
    return out


def _run_gmsh(task: PaperTask) -> dict[str, Any]:
    from quadfront.bench.gmsh_peer import gmsh_available, gmsh_quad_mesh
    from quadfront.quality import report
    from quadfront.seeding import seed

    case = task.case
    rec: dict[str, Any] = {"mesher": "gmsh", "route": task.route, "boundary": task.boundary,
                           "valid": False, "error": None}
    t0 = time.perf_counter()
    try:
        if not gmsh_available():
            rec["error"] = "gmsh is not installed"
            return rec
        fixed = seed(case.domain, case.size) if task.boundary == "seeds" else None
        points, quads, info = gmsh_quad_mesh(case.domain, case.size, route=task.route,
                                             seeds=fixed, timeout=task.gmsh_timeout)
        rec["wall_s"] = time.perf_counter() - t0
        rec.update(report(points, quads, time_s=info["time_s"]))
        rec["triangles"] = int(info.get("triangles", 0))
        rec["gmsh_version"] = info.get("gmsh_version")
        reasons = gmsh_reasons(case.domain, points, quads, fixed, rec["triangles"])
        rec["valid"] = not reasons
        rec["reasons"] = reasons[:3]
    except Exception as exc:  # noqa: BLE001 - includes TimeoutError and Gmsh's own failures
        rec["error"] = error_text(exc)
        rec["wall_s"] = time.perf_counter() - t0
    return rec


def available_policies(requested: Sequence[str]) -> tuple[list[str], list[tuple[str, str]]]:
    """(policies that can run, [(policy, why it is skipped)]): known to `quadfront.meshing`
    (``POLICIES``) and, for a learned one, with weights that load."""
    from quadfront import meshing

    ok: list[str] = []
    skipped: list[tuple[str, str]] = []
    for policy in dict.fromkeys(requested):
        if policy not in meshing.POLICIES:
            why = (f"'{policy}' is not in quadfront.meshing.POLICIES "
                   f"({', '.join(meshing.POLICIES)})")
            skipped.append((policy, why))
            continue
        try:
            meshing.policy_weights(policy)
        except Exception as exc:  # noqa: BLE001 - WeightsError, or a broken file
            skipped.append((policy, f"its weights do not load ({error_text(exc)})"))
            continue
        ok.append(policy)
    return ok, skipped


def _best_gmsh(recs: list[dict[str, Any]]) -> dict[str, Any]:
    """The valid all-quad record of highest R_fin (else the first), with every route's gist."""
    valid = [r for r in recs if r.get("valid")]
    best = dict(max(valid, key=lambda r: r["r_fin"]) if valid else recs[0])
    best["routes"] = [{"route": r["route"], "valid": bool(r.get("valid")),
                       "quads": r.get("quads"), "r_fin": r.get("r_fin"),
                       "time_s": r.get("time_s"), "why": _why(r) if not r.get("valid") else None}
                      for r in recs]
    return best


def _why(rec: dict[str, Any]) -> str:
    return rec.get("error") or "; ".join(rec.get("reasons") or []) or "unknown"


def run(specs: Sequence[PaperDomain], policies: Sequence[str], *, size_factor: float = 1.0,
        gmsh_routes: Sequence[str] = GMSH_ROUTES,
        gmsh_boundaries: Sequence[str] = GMSH_BOUNDARIES, jobs: int = 1,
        timeout: float | None = QUADFRONT_TIMEOUT_S, gmsh_timeout: float = 120.0,
        progress: Callable[[int, int, str, str, dict[str, Any]], None] | None = None,
        ) -> tuple[list[dict[str, Any]], dict[tuple[str, str], dict[str, np.ndarray]]]:
    """Mesh every domain with every policy and Gmsh route; (records, quadfront meshes).

    One record per domain, in order: the domain's facts, ``quadfront`` (policy -> record) and
    ``gmsh`` (boundary -> best route's record, with ``routes``). Meshes are keyed by
    ``(domain name, policy)``: ``points``, ``quads``, ``region``. ``progress(done, total,
    domain, label, record)`` is called as each task finishes.
    """

    cases = [spec.case(size_factor) for spec in specs]
    tasks: list[PaperTask] = []
    for spec, case in zip(specs, cases):
        tasks += [PaperTask(case, "quadfront", policy, layers=spec.layers) for policy in policies]
        tasks += [PaperTask(case, "gmsh", route=route, boundary=boundary,
                            gmsh_timeout=gmsh_timeout)
                  for boundary in gmsh_boundaries for route in gmsh_routes
                  if not (boundary == "seeds" and route == "quasi")]
    finished = 0

    def report(i: int, rec: dict[str, Any]) -> None:
        nonlocal finished
        finished += 1
        if progress is not None:
            progress(finished, len(tasks), tasks[i].case.name, task_label(tasks[i]), rec)

    results = run_tasks(tasks, jobs=jobs, timeout=timeout, progress=report, run=run_paper_task)
    records: list[dict[str, Any]] = []
    meshes: dict[tuple[str, str], dict[str, np.ndarray]] = {}
    for spec, case in zip(specs, cases):
        dom = case.domain
        entry: dict[str, Any] = {
            "domain": spec.name, "title": spec.title, "size": case.size,
            "regions": len(dom.regions), "holes": sum(len(r.holes) for r in dom.regions),
            "input_vertices": dom.n_vertices, "min_corner_angle": min_corner_angle(dom),
            "quadfront": {}, "gmsh": {},
        }
        gmsh_runs: dict[str, list[dict[str, Any]]] = {}
        for task, rec in zip(tasks, results):
            if task.case is not case:
                continue
            rec = dict(rec)
            mesh_arrays = rec.pop("_mesh", None)
            if task.mesher == "quadfront":
                rec.setdefault("mesher", "quadfront")
                rec.setdefault("policy", task.policy)
                entry["quadfront"][task.policy] = rec
                if mesh_arrays is not None:
                    meshes[(spec.name, task.policy)] = mesh_arrays
            else:
                rec.setdefault("route", task.route)
                rec.setdefault("boundary", task.boundary)
                gmsh_runs.setdefault(task.boundary, []).append(rec)
        entry["gmsh"] = {b: _best_gmsh(recs) for b, recs in gmsh_runs.items()}
        records.append(entry)
    return records, meshes


def task_label(task: PaperTask) -> str:
    if task.mesher == "quadfront":
        return f"quadfront {task.policy}"
    return f"gmsh {task.route}" + (" @seeds" if task.boundary == "seeds" else "")


# --------------------------------------------------------------------------- results


def compared_policies(records: Sequence[dict[str, Any]]) -> list[str]:
    """The policies checked against Gmsh: rl when it ran, else every policy that ran."""
    ran = list(dict.fromkeys(p for r in records for p in r["quadfront"]))
    return ["rl"] if "rl" in ran else ran


def comparisons(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per domain, compared policy and Gmsh boundary: is quadfront's R_fin >= Gmsh's?

    An invalid or failed quadfront mesh counts as no; a Gmsh run without a valid all-quad
    mesh counts as yes (with a note); both are said in ``note``.
    """
    out = []
    for r in records:
        for policy in compared_policies(records):
            q = r["quadfront"].get(policy)
            if q is None:
                continue
            for boundary, g in r["gmsh"].items():
                row = {"domain": r["domain"], "policy": policy, "r_fin": q.get("r_fin"),
                       "gmsh_boundary": boundary, "gmsh_route": g.get("route"),
                       "gmsh_r_fin": g.get("r_fin") if g.get("valid") else None, "note": None}
                if not q.get("valid"):
                    row["ge"], row["note"] = False, "quadfront mesh not valid"
                elif not g.get("valid"):
                    row["ge"], row["note"] = True, "gmsh made no valid all-quad mesh"
                else:
                    row["ge"] = bool(q["r_fin"] >= g["r_fin"])
                out.append(row)
    return out


def _rows(records: Sequence[dict[str, Any]]) -> list[tuple[dict[str, Any], str, dict[str, Any]]]:
    """(domain record, mesher label, run record) in table order."""
    rows = []
    for r in records:
        for policy, q in r["quadfront"].items():
            rows.append((r, f"quadfront {policy}", q))
        for boundary, g in r["gmsh"].items():
            rows.append((r, f"gmsh {g.get('route')}" + (" @seeds" if boundary == "seeds" else ""),
                         g))
    return rows


def _status(rec: dict[str, Any]) -> str:
    if rec.get("error"):
        return "ERROR"
    return "yes" if rec.get("valid") else "NO"


TEXT_HEADERS = ("domain", "mesher", "valid", "vert", "elem", "AR_best", "AR_worst", "EP", "EP%",
                "cEP", "cEP%", "ang_min", "ang_max", "SJ_worst", "SJ_best", "time_s", "R_fin")


def table_text(records: Sequence[dict[str, Any]]) -> str:
    """The plain-text table: one row per domain and mesher, Table 2's columns and R_fin."""
    rows = []
    last = None
    for r, label, rec in _rows(records):
        rows.append([
            r["domain"] if r["domain"] != last else "", label, _status(rec),
            fmt(rec.get("vertices"), "d"), fmt(rec.get("quads"), "d"),
            fmt(rec.get("aspect_best"), ".2f"), fmt(rec.get("aspect_worst"), ".2f"),
            fmt(rec.get("ep"), "d"), fmt(pct(rec.get("ep_frac")), ".1f"),
            fmt(rec.get("cep"), "d"), fmt(pct(rec.get("cep_frac")), ".1f"),
            fmt(rec.get("angle_min"), ".1f"), fmt(rec.get("angle_max"), ".1f"),
            fmt(rec.get("sj_worst"), ".3f"), fmt(rec.get("sj_best"), ".3f"),
            fmt(rec.get("time_s"), ".2f"), fmt(rec.get("r_fin"), ".3f"),
        ])
        last = r["domain"]
    return table(TEXT_HEADERS, rows)


def _pair(a: Any, b: Any, spec: str) -> str:
    return f"[{fmt(a, spec)}, {fmt(b, spec)}]"


def table_markdown(records: Sequence[dict[str, Any]]) -> str:
    """The table as Markdown with the paper's Table 2 headers (`quality.TABLE2_COLUMNS`)."""
    from quadfront.quality import TABLE2_COLUMNS, table2_row

    head = ["Domain", "Mesher", TABLE2_COLUMNS["mesh_size"], TABLE2_COLUMNS["aspect_ratio"],
            TABLE2_COLUMNS["valence"], "EP, cEP (% of vertices)", TABLE2_COLUMNS["angle"],
            TABLE2_COLUMNS["jacobian"], TABLE2_COLUMNS["time"], "R_fin", "Valid"]
    lines = ["| " + " | ".join(h.replace("#", "\\#") for h in head) + " |",
             "|" + "|".join(["---"] * 2 + ["---:"] * (len(head) - 3) + [":---:"]) + "|"]
    last = None
    for r, label, rec in _rows(records):
        cells = [f"**{r['title']}**" if r["domain"] != last else "", label]
        if rec.get("quads"):
            t2 = table2_row(rec)
            cells += [
                "[{:,}, {:,}]".format(*t2["mesh_size"]),
                _pair(*t2["aspect_ratio"], ".1f"),
                "[{}, {}]".format(*t2["valence"]),
                f"{fmt(pct(rec['ep_frac']), '.1f')}, {fmt(pct(rec['cep_frac']), '.1f')}",
                f"[{fmt(t2['angle'][0], '.0f')}°, {fmt(t2['angle'][1], '.0f')}°]",
                _pair(*t2["jacobian"], ".2f"),
                fmt(t2["time"], ".2f"),
                fmt(rec.get("r_fin"), ".3f"),
            ]
        else:
            cells += ["-"] * 8
        cells.append(_status(rec).lower())
        lines.append("| " + " | ".join(cells) + " |")
        last = r["domain"]
    return "\n".join(lines)


def comparison_lines(records: Sequence[dict[str, Any]]) -> list[str]:
    """Per domain: compared policy's R_fin against each Gmsh boundary's, and a tally."""
    comp = comparisons(records)
    lines = []
    for r in records:
        mine = [c for c in comp if c["domain"] == r["domain"]]
        for policy in dict.fromkeys(c["policy"] for c in mine):
            parts = []
            for c in (c for c in mine if c["policy"] == policy):
                where = "own boundary" if c["gmsh_boundary"] == "domain" else "on seeds"
                verdict = "yes" if c["ge"] else "no"
                if c["note"]:
                    verdict += f" ({c['note']})"
                parts.append(f"gmsh {where} {fmt(c['gmsh_r_fin'])}: {verdict}")
            lines.append(f"{r['domain']}: {policy} {fmt(comp_rfin(mine, policy))} >= "
                         + "; ".join(parts))
    for policy in dict.fromkeys(c["policy"] for c in comp):
        for boundary in dict.fromkeys(c["gmsh_boundary"] for c in comp):
            sel = [c for c in comp if c["policy"] == policy and c["gmsh_boundary"] == boundary]
            where = "its own boundary" if boundary == "domain" else "quadfront's seeds"
            lines.append(f"{policy}: R_fin >= gmsh ({where}) on {sum(c['ge'] for c in sel)} of "
                         f"{len(sel)} domains")
    return lines


def comp_rfin(rows: Sequence[dict[str, Any]], policy: str) -> float | None:
    for c in rows:
        if c["policy"] == policy:
            return c["r_fin"]
    return None


def problem_lines(records: Sequence[dict[str, Any]]) -> list[str]:
    """One line per mesh that is not valid (or failed), and per Gmsh route that was not."""
    lines = []
    for r in records:
        for policy, q in r["quadfront"].items():
            if not q.get("valid"):
                lines.append(f"{r['domain']} [quadfront {policy}]: {_why(q)}")
            lay = q.get("layers")
            if lay and not lay.get("valid"):
                lines.append(f"{r['domain']} [quadfront {policy}, {lay['n']} layers]: {_why(lay)}")
        for boundary, g in r["gmsh"].items():
            for route in g.get("routes", []):
                if not route["valid"]:
                    at = " @seeds" if boundary == "seeds" else ""
                    lines.append(f"{r['domain']} [gmsh {route['route']}{at}]: {route['why']}")
    return lines


def layer_lines(records: Sequence[dict[str, Any]]) -> list[str]:
    """The paper's footnote: worst aspect ratio without and with boundary layers."""
    lines = []
    for r in records:
        for policy, q in r["quadfront"].items():
            lay = q.get("layers")
            if not lay or lay.get("error"):
                continue
            lines.append(
                f"{r['domain']} [quadfront {policy}] with {lay['n']} boundary layers on the "
                f"holes: {'valid' if lay['valid'] else 'NOT valid'}, {lay['quads']} quads, "
                f"worst aspect ratio {fmt(q.get('aspect_worst'), '.1f')} -> "
                f"{fmt(lay['aspect_worst'], '.1f')}, worst scaled Jacobian "
                f"{fmt(lay['sj_worst'], '.2f')}")
    return lines


# --------------------------------------------------------------------------- figures


def hardest_windows(points: np.ndarray, quads: np.ndarray, size: float, count: int = 2
                    ) -> list[tuple[tuple[float, float, float, float], str]]:
    """Up to ``count`` zoom windows on the hardest places: (window, title).

    First the worst quad (lowest scaled Jacobian); then the densest cluster of extraordinary
    points (the EP with the most EPs within the window's half-width, the window centred on
    that cluster's mean) not overlapping the first window. Windows are squares of half-width
    ``max(4 size, 6 x the worst quad's mean edge)``, at most a quarter of the mesh's span,
    moved inside the mesh's bounding box.
    """
    from quadfront.plot import extraordinary_points
    from quadfront.quality import per_quad_scaled_jacobian

    points = np.asarray(points, dtype=np.float64)
    quads = np.asarray(quads, dtype=np.int64)
    if not len(quads):
        return []
    span = float(np.ptp(points, axis=0).max())
    sj = per_quad_scaled_jacobian(points, quads)
    worst = int(np.argmin(sj))
    corners = points[quads[worst]]
    edge = float(np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1).mean())
    half = min(max(4.0 * size, 6.0 * edge), 0.25 * span)

    lo, hi = points.min(axis=0), points.max(axis=0)

    def square(c: np.ndarray) -> tuple[float, float, float, float]:
        # moved inside the mesh's bounding box where it fits, so no window sticks out
        c = np.where(hi - lo > 2.0 * half, np.clip(c, lo + half, hi - half), 0.5 * (lo + hi))
        return (float(c[0] - half), float(c[1] - half), float(c[0] + half), float(c[1] + half))

    first = square(corners.mean(axis=0))
    out = [(first, f"worst quad: scaled Jacobian {sj[worst]:.2f}")]
    eps = points[extraordinary_points(points, quads)]
    if count > 1 and len(eps) >= 3:
        near = np.zeros(len(eps), dtype=np.int64)
        for start in range(0, len(eps), 512):  # chunks keep the distance matrix small
            d = np.linalg.norm(eps[start:start + 512, None, :] - eps[None, :, :], axis=2)
            near[start:start + 512] = (d <= half).sum(axis=1)
        for k in np.argsort(-near, kind="stable"):
            if near[k] < 3:
                break
            window = square(eps[np.linalg.norm(eps - eps[k], axis=1) <= half].mean(axis=0))
            if max(abs(window[0] - first[0]), abs(window[1] - first[1])) >= 2.0 * half:
                inside = int(((eps[:, 0] >= window[0]) & (eps[:, 0] <= window[2])
                              & (eps[:, 1] >= window[1]) & (eps[:, 1] <= window[3])).sum())
                out.append((window, f"densest EP cluster: {inside} EPs"))
                break
    return out[:count]


def figure_policy(record: dict[str, Any], choice: str = "auto") -> str | None:
    """The policy drawn for a domain: ``choice``, or for "auto" rl if it made a valid mesh,
    else the valid policy of highest R_fin (None when no policy made a valid mesh)."""
    q = record["quadfront"]
    if choice != "auto":
        return choice if choice in q and q[choice].get("quads") else None
    valid = {p: r for p, r in q.items() if r.get("valid")}
    if "rl" in valid:
        return "rl"
    if not valid:
        return None
    return max(valid, key=lambda p: valid[p]["r_fin"])


def write_figures(records: Sequence[dict[str, Any]],
                  meshes: dict[tuple[str, str], dict[str, np.ndarray]], out_dir: str | Path,
                  choice: str = "auto", dpi: int = 100) -> list[Path]:
    """One PNG per domain (``<domain>.png``): the mesh of the figure policy (`figure_policy`),
    EPs in red, the worst quad outlined in magenta, zooms on the hardest places
    (`hardest_windows`). Returns the paths written."""
    from quadfront.plot import save_png
    from quadfront.quality import per_quad_scaled_jacobian

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for r in records:
        policy = figure_policy(r, choice)
        if policy is None or (r["domain"], policy) not in meshes:
            continue
        m = meshes[(r["domain"], policy)]
        rec = r["quadfront"][policy]
        windows = hardest_windows(m["points"], m["quads"], r["size"])
        worst = int(np.argmin(per_quad_scaled_jacobian(m["points"], m["quads"])))
        spec = paper_domain(r["domain"])
        title = (f"{r['title']}: quadfront {policy}, {rec['quads']:,} quads, "
                 f"EP {fmt(pct(rec['ep_frac']), '.1f')} %, R_fin {fmt(rec['r_fin'])}"
                 + ("" if rec.get("valid") else " (NOT VALID)"))
        path = save_png(out_dir / f"{r['domain']}.png", m["points"], m["quads"], dpi=dpi,
                        width=10.0, title=title, color=spec.color, region=m["region"],
                        highlight=[worst],
                        zooms=[w for w, _ in windows], zoom_titles=[t for _, t in windows])
        written.append(path)
    return written


# --------------------------------------------------------------------------- the command


def _names(text: str | None) -> list[str]:
    return [w.strip() for w in (text or "").split(",") if w.strip()]


def _commit() -> str | None:
    """The git commit of this source tree (with ``-dirty``), if it is a git checkout."""
    import subprocess

    root = Path(__file__).resolve().parents[3]
    try:
        out = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty"],
                             capture_output=True, text=True, timeout=10, check=False,
                             stdin=subprocess.DEVNULL)
    except (OSError, subprocess.SubprocessError):
        return None
    return (out.stdout.strip() or None) if out.returncode == 0 else None


def command(args: Any) -> int:
    """``quadfront bench paper`` (arguments from `commands`'s parser); the exit code.

    0 when every quadfront mesh is valid, 1 otherwise, 2 for bad options.
    """
    import json

    from quadfront.bench.gmsh_peer import ROUTES

    try:
        specs = ([paper_domain(n) for n in _names(args.domains)] if args.domains
                 else list(PAPER_DOMAINS))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    routes = _names(args.gmsh_routes)
    bad = sorted(set(routes) - set(ROUTES))
    if bad or not routes:
        print(f"error: unknown gmsh route {', '.join(bad) or '(none)'} "
              f"(choose from {', '.join(ROUTES)})", file=sys.stderr)
        return 2
    if not (math.isfinite(args.size_factor) and args.size_factor > 0):
        print("error: --size-factor must be a positive number", file=sys.stderr)
        return 2
    boundaries = [] if args.no_gmsh else (
        list(GMSH_BOUNDARIES) if args.gmsh_boundary == "both" else [args.gmsh_boundary])

    policies, skipped = available_policies(_names(args.policies))
    if args.figure_policy != "auto" and args.figure_policy not in policies:
        print(f"error: --figure-policy {args.figure_policy} is not among the policies run "
              f"({', '.join(policies) or 'none'})", file=sys.stderr)
        return 2
    peer = "no gmsh" if not boundaries else (
        f"gmsh routes {', '.join(routes)} on "
        + " and ".join("its own boundary" if b == "domain" else "quadfront's seeds"
                       for b in boundaries))
    print(f"paper benchmark: {len(specs)} domains, size factor {args.size_factor:g}, "
          f"policies {', '.join(policies) or 'none'}; {peer}; "
          + (f"{args.jobs} worker process{'es' if args.jobs > 1 else ''}" if args.jobs > 0
             else "in this process"), flush=True)
    for policy, why in skipped:
        print(f"{policy} skipped: {why}", flush=True)
    if not policies:
        print("error: no quadfront policy can run", file=sys.stderr)
        return 2

    def progress(done: int, total: int, name: str, label: str, rec: dict[str, Any]) -> None:
        if not args.quiet:
            status = _status(rec) if not rec.get("error") else f"ERROR {rec['error']}"
            print(f"  [{done}/{total}] {name} {label}: {status}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    records, meshes = run(specs, policies, size_factor=args.size_factor, gmsh_routes=routes,
                          gmsh_boundaries=boundaries, jobs=args.jobs, timeout=args.timeout,
                          gmsh_timeout=args.gmsh_timeout, progress=progress)
    wall = time.perf_counter() - t0
    print(table_text(records))
    if "seeds" in boundaries:
        print("  @seeds: Gmsh given quadfront's boundary seeds (the same polygon as quadfront); "
              "otherwise Gmsh discretises the domain itself.")
    print("  EP: interior vertices of valence != 4; cEP: edges joining two EPs; % of all "
          "vertices. SJ: scaled Jacobian; time_s: meshing only.")
    problems = problem_lines(records)
    if problems:
        print("\nproblems:")
        for line in problems:
            print(f"  {line}")
    extra = layer_lines(records)
    if extra:
        print()
        for line in extra:
            print(line)
    comp = comparison_lines(records) if boundaries else []
    if comp:
        print("\nR_fin (paper eq. 13) of quadfront >= Gmsh's:")
        for line in comp:
            print(f"  {line}")
    print(f"\nwall time {wall:.1f} s")

    argv = getattr(args, "argv", None) or ["paper"]
    meta = {"command": "quadfront bench " + " ".join(shlex.quote(a) for a in argv),
            "size_factor": args.size_factor, "policies": policies,
            "skipped_policies": dict(skipped), "gmsh_routes": routes,
            "gmsh_boundaries": boundaries, "jobs": args.jobs, "commit": _commit(),
            "machine": {"cpus": os.cpu_count(), "processor": platform.processor() or None,
                        "python": platform.python_version()},
            "wall_s": wall}
    if args.json:
        payload = {**meta, "domains": records, "comparisons": comparisons(records)}
        Path(args.json).write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    if args.markdown:
        stamp = (f"<!-- {meta['command']} | commit {meta['commit']} | "
                 f"{meta['machine']['cpus']} cpus -->")
        text = [stamp, table_markdown(records), ""]
        text += [f"- {line}" for line in [*extra, *comp]]
        Path(args.markdown).write_text("\n".join(text).rstrip() + "\n", encoding="utf-8")
        print(f"wrote {args.markdown}")
    if not args.no_figures:
        for path in write_figures(records, meshes, args.figures, args.figure_policy):
            print(f"wrote {path}")
    ok = all(q.get("valid") for r in records for q in r["quadfront"].values())
    return 0 if ok else 1
