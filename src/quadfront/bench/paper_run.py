"""The paper's benchmark run: every paper domain meshed by every available quadfront policy
and by Gmsh's all-quad routes (same domain, same size, one run), each mesh validated and
measured (the paper's Table 2 columns plus ``R_fin``).

`run` returns one record per domain; `quadfront.bench.paper_report` turns the records into
tables and figures, ``quadfront bench paper`` (`quadfront.bench.commands`) runs both.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadfront.bench.paper import PaperDomain
from quadfront.bench.paper_report import failure_reason
from quadfront.bench.runner import error_text, gmsh_reasons, run_tasks
from quadfront.bench.suites import Case
from quadfront.domain import min_corner_angle

__all__ = [
    "GMSH_BOUNDARIES",
    "GMSH_ROUTES",
    "PaperTask",
    "available_policies",
    "run",
    "run_paper_task",
    "task_label",
]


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
                       "time_s": r.get("time_s"), "why": failure_reason(r) if not r.get("valid") else None}
                      for r in recs]
    return best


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
