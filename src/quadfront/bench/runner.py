"""Benchmark cases run in worker processes: one case's record, the pool, the suite summary.

A case that raises, hangs past its timeout or kills its worker (spawned processes) is
recorded as invalid, never fatal; `run_tasks` returns the records in task order, so the
output depends only on the measurements. `run_quadfront` meshes and validates one case,
`run_gmsh` runs Gmsh's all-quad route on the same domain and size (optionally on
quadfront's boundary seeds), `summarize` gives the suite's numbers. The ``quadfront bench``
command is `quadfront.bench.commands`.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

from quadfront.bench.suites import Case, tiny_domain
from quadfront.domain import min_corner_angle

__all__ = ["Task", "run_cases", "run_gmsh", "run_quadfront", "run_tasks", "summarize"]

GMSH_TIMEOUT_S = 120.0
"""Wall-clock limit for one Gmsh run (it can stall on thin slots)."""
SJ_GOOD = 0.3
"""A mesh whose worst scaled Jacobian is at least this counts as free of bad elements."""
SMOOTH_ANGLE_DEG = 20.0
"""Cases whose sharpest corner is at least this are held to the SJ_GOOD bar."""


# --------------------------------------------------------------------------- one case


def _mesh_numbers(points: Any, quads: Any, time_s: float | None) -> dict[str, Any]:
    from quadfront.quality import report

    rep = report(points, quads, time_s=time_s)
    keys = ("quads", "vertices", "sj_worst", "sj_mean", "ep_frac", "cep_frac",
            "boundary_irregular_frac", "angle_min",
            "angle_max", "aspect_worst", "r_fin")
    return {k: rep.get(k) for k in keys}


INTERIOR_DEPTH = 3.0
"""``interior_size`` averages over the quads at least this many sizes from the boundary."""


def interior_size(domain: Any, points: Any, quads: Any, size: float) -> float | None:
    """Mean sqrt(quad area) / ``size`` over the quads whose centroid is at least
    ``INTERIOR_DEPTH`` sizes from the domain's boundary (None if there are none): what the
    mesher makes of the asked size away from what the boundary forces."""
    import numpy as np
    import shapely

    from quadfront.geometry import cell_areas

    points, quads = np.asarray(points), np.asarray(quads)
    s = np.sqrt(np.abs(cell_areas(points, quads)))
    outline = shapely.union_all([r.to_shapely() for r in domain.regions]).boundary
    c = points[quads].mean(axis=1)
    deep = shapely.distance(outline, shapely.points(c[:, 0], c[:, 1])) >= INTERIOR_DEPTH * size
    return float(s[deep].mean() / size) if deep.any() else None


def error_text(exc: BaseException) -> str:
    """One line naming ``exc``: its type and the first line of its message (at most 300 characters)."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:300]


@dataclass(frozen=True)
class Task:
    """One mesher on one case: ``mesher`` is "quadfront" or "gmsh"."""

    case: Case
    mesher: str
    policy: str = "rules"
    gmsh_seeds: bool = False
    cleanup: bool | str = True
    weights: str | None = None
    hold_size: bool = False


def case_record(case: Case) -> dict[str, Any]:
    """What a record says about the case itself (name, tags, size, sharpest corner)."""
    return {"name": case.name, "tags": list(case.tags), "size": case.size,
            "min_angle": min_corner_angle(case.domain)}


def run_quadfront(case: Case, policy: str = "rules", cleanup: bool | str = True,
                  weights: str | None = None, hold_size: bool = False) -> dict[str, Any]:
    """Mesh (unvalidated) then validate one case; a JSON-able record of the numbers.

    ``weights``: a weights ``.npz`` for a learned policy instead of the shipped one;
    ``hold_size``: ``mesh(hold_size=)``.

    Exceptions become ``error`` strings: the engine is allowed to fail, the benchmark is not.
    """
    rec: dict[str, Any] = {"valid": False, "error": None}
    t0 = time.perf_counter()
    try:
        from quadfront.meshing import mesh

        m = mesh(case.domain, case.size, policy=policy, validate=False, cleanup=cleanup,
                 weights=weights, hold_size=hold_size)
        rec["wall_s"] = time.perf_counter() - t0
        rec.update(_mesh_numbers(m.points, m.quads, m.info.get("time_s")))
        rec["interior_size"] = interior_size(case.domain, m.points, m.quads, case.size)
        rec["time_s"] = float(m.info.get("time_s", rec["wall_s"]))
        rec["fallbacks"] = {str(k): int(v) for k, v in m.info.get("fallbacks", {}).items()}
        rec["steps"] = int(sum(m.info.get("type_counts", {}).values()))
        reasons = m.validate()
        rec["valid"] = not reasons
        rec["reasons"] = reasons[:3]
    except Exception as exc:  # noqa: BLE001 - a failing case is a result, not a crash
        rec["error"] = error_text(exc)
        rec["wall_s"] = time.perf_counter() - t0
    return rec


def run_gmsh(case: Case, timeout: float = GMSH_TIMEOUT_S, seeds: bool = False
             ) -> dict[str, Any]:
    """Mesh one case with Gmsh's all-quad subdivision route and validate it; a record.

    ``seeds``: Gmsh gets quadfront's boundary seeds for the case (the same boundary
    discretisation; validated against the seeded polygon), else the domain's own vertices.
    """
    rec: dict[str, Any] = {"valid": False, "error": None}
    t0 = time.perf_counter()
    try:
        from quadfront.bench.gmsh_peer import gmsh_available, gmsh_quad_mesh
        from quadfront.seeding import seed

        if not gmsh_available():
            rec["error"] = "gmsh is not installed"
            return rec
        fixed = seed(case.domain, case.size) if seeds else None
        points, quads, info = gmsh_quad_mesh(case.domain, case.size, seeds=fixed,
                                             timeout=timeout)
        rec["wall_s"] = time.perf_counter() - t0
        rec.update(_mesh_numbers(points, quads, info["time_s"]))
        rec["interior_size"] = interior_size(case.domain, points, quads, case.size)
        rec["time_s"] = float(info["time_s"])
        rec["triangles"] = int(info.get("triangles", 0))
        reasons = gmsh_reasons(case.domain, points, quads, fixed, rec["triangles"])
        rec["valid"] = not reasons
        rec["reasons"] = reasons[:3]
    except Exception as exc:  # noqa: BLE001 - includes TimeoutError and Gmsh's own failures
        rec["error"] = error_text(exc)
        rec["wall_s"] = time.perf_counter() - t0
    return rec


def gmsh_reasons(domain: Any, points: Any, quads: Any, fixed: Any, triangles: int) -> list[str]:
    """Why a Gmsh mesh is not a valid all-quad mesh of ``domain`` (or of quadfront's seeded
    polygon, corners included, when Gmsh got the seeds ``fixed``); empty when it is."""
    from quadfront.meshing import seeded_domain
    from quadfront.validate import check

    if fixed is None:
        reasons = check(points, quads, domain)
    else:
        reasons = check(points, quads, seeded_domain(fixed), corners=fixed.points[fixed.corner])
    if triangles:
        reasons.insert(0, f"{triangles} triangles left (not all-quad)")
    return reasons


def run_task(task: Task) -> dict[str, Any]:
    """The record of one task (see `run_quadfront`, `run_gmsh`)."""
    if task.mesher == "gmsh":
        return run_gmsh(task.case, seeds=task.gmsh_seeds)
    return run_quadfront(task.case, task.policy, task.cleanup, task.weights, task.hold_size)


# --------------------------------------------------------------------------- worker pool


def _warm_up(policy: str) -> None:
    """Mesh a tiny domain once so compilation and cache loading stay out of the timings."""
    try:
        from quadfront.meshing import mesh

        domain, size = tiny_domain()
        mesh(domain, size, policy=policy, validate=False)
    except Exception:  # noqa: BLE001, S110 - a broken engine shows up in the real cases
        pass


def _worker(conn: Connection, run: Callable[[Any], dict[str, Any]] | None = None) -> None:
    """Worker process: run the tasks received on ``conn`` (by ``run``, default `run_task`)
    until it receives None."""
    run = run or run_task
    warm: set[str] = set()
    while True:
        task = conn.recv()
        if task is None:
            return
        try:
            if task.mesher == "quadfront" and task.policy not in warm:
                _warm_up(task.policy)
                warm.add(task.policy)
            rec = run(task)
        except BaseException as exc:  # noqa: BLE001 - e.g. an import error outside the case
            rec = {"valid": False, "error": error_text(exc)}
        conn.send(rec)


@dataclass
class _Slot:
    process: Any
    conn: Connection
    task: int | None = None
    started: float = field(default=0.0)


def run_tasks(tasks: Sequence[Any], *, jobs: int = 2, timeout: float | None = None,
              progress: Callable[[int, dict[str, Any]], None] | None = None,
              run: Callable[[Any], dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Records of `run_task` (or of ``run``) for every task, in task order.

    ``jobs`` >= 1: that many spawned worker processes; a quadfront task running longer than
    ``timeout`` seconds (a Gmsh task: its own limit plus a margin; a task with a
    ``time_limit`` attribute: that), or whose worker dies, is recorded as failed and its
    worker replaced. ``jobs`` 0: run in this process (no isolation, no timeout).

    ``run`` (a module-level function, so that workers can import it) replaces `run_task`;
    its tasks need ``mesher`` and ``policy`` attributes (quadfront tasks warm up their
    policy first).
    """
    run = run or run_task
    results: list[dict[str, Any]] = [{} for _ in tasks]

    def done(i: int, rec: dict[str, Any]) -> None:
        results[i] = rec
        if progress is not None:
            progress(i, rec)

    if jobs <= 0:
        for policy in sorted({t.policy for t in tasks if t.mesher == "quadfront"}):
            _warm_up(policy)
        for i, task in enumerate(tasks):
            done(i, run(task))
        return results

    def limit(task: Any) -> float | None:
        own = getattr(task, "time_limit", None)
        if own is not None:
            return float(own)
        if task.mesher == "gmsh":
            return GMSH_TIMEOUT_S + 30.0
        return timeout

    ctx = mp.get_context("spawn")
    pending = deque(range(len(tasks)))
    slots: list[_Slot] = []

    def start() -> _Slot:
        parent, child = ctx.Pipe()
        process = ctx.Process(target=_worker, args=(child, run), daemon=True)
        process.start()
        child.close()
        return _Slot(process, parent)

    def assign(slot: _Slot) -> None:
        slot.task = None
        if pending:
            i = pending.popleft()
            slot.conn.send(tasks[i])
            slot.task, slot.started = i, time.monotonic()

    def replace(k: int) -> _Slot:
        _stop(slots[k])
        slots[k] = start()
        return slots[k]

    try:
        for _ in range(min(jobs, len(tasks))):
            slots.append(start())
            assign(slots[-1])
        while any(s.task is not None for s in slots):
            busy = {s.conn: k for k, s in enumerate(slots) if s.task is not None}
            for conn in wait(list(busy), timeout=0.5):
                k = busy[conn]
                i = slots[k].task
                if i is None:
                    continue
                try:
                    rec = conn.recv()
                except (EOFError, OSError):
                    slots[k].process.join(5.0)
                    code = slots[k].process.exitcode
                    rec = {"valid": False, "error": f"worker process died (exit code {code})"}
                    replace(k)
                done(i, rec)
                assign(slots[k])
            now = time.monotonic()
            for k, slot in enumerate(slots):
                if slot.task is None:
                    continue
                allowed = limit(tasks[slot.task])
                if allowed is not None and now - slot.started > allowed:
                    i = slot.task
                    done(i, {"valid": False, "error": f"timed out after {allowed:g} s"})
                    assign(replace(k))
    finally:
        for slot in slots:
            _stop(slot, graceful=slot.task is None)
    return results


def run_cases(cases: Sequence[Case], *, policy: str = "rules", gmsh: bool = False,
              gmsh_seeds: bool = False, jobs: int = 2, timeout: float | None = None,
              cleanup: bool | str = True, weights: str | None = None, hold_size: bool = False,
              progress: Callable[[str, str, dict[str, Any]], None] | None = None
              ) -> list[dict[str, Any]]:
    """One record per case, in case order: the case, quadfront's numbers, ``gmsh`` (if asked).

    ``progress(case name, mesher, record)`` is called as each task finishes.
    """
    tasks = []
    for case in cases:
        tasks.append(Task(case, "quadfront", policy, cleanup=cleanup, weights=weights,
                          hold_size=hold_size))
        if gmsh:
            tasks.append(Task(case, "gmsh", policy, gmsh_seeds))

    def report(i: int, rec: dict[str, Any]) -> None:
        if progress is not None:
            progress(tasks[i].case.name, tasks[i].mesher, rec)

    results = run_tasks(tasks, jobs=jobs, timeout=timeout, progress=report)
    records: dict[str, dict[str, Any]] = {}
    for task, rec in zip(tasks, results):
        entry = records.setdefault(task.case.name, case_record(task.case))
        if task.mesher == "gmsh":
            entry["gmsh"] = rec
        else:
            entry.update(rec)
    return [records[case.name] for case in cases]


def _stop(slot: _Slot, graceful: bool = False) -> None:
    """End a worker started by `run_tasks` (asked to exit when idle, else killed)."""
    if graceful and slot.process.is_alive():
        try:
            slot.conn.send(None)
        except OSError:
            pass
        slot.process.join(2.0)
    if slot.process.is_alive():
        slot.process.kill()
        slot.process.join(5.0)
    slot.conn.close()


# --------------------------------------------------------------------------- summary


def _side_summary(recs: Sequence[dict[str, Any]], angles: Sequence[float]) -> dict[str, Any]:
    """Quality numbers over one mesher's records (``angles``: each case's sharpest corner)."""
    valid = [r for r in recs if r.get("valid")]
    smooth = [(r, a) for r, a in zip(recs, angles) if a >= SMOOTH_ANGLE_DEG]
    smooth_valid = [r for r, _ in smooth if r.get("valid")]
    sj_smooth = [r["sj_worst"] for r in smooth_valid]
    ep = [r["ep_frac"] for r in valid]
    inner = sorted(r["interior_size"] for r in valid if r.get("interior_size") is not None)
    return {
        "valid": len(valid),
        "total": len(recs),
        "sj_mean_mean": _mean([r["sj_mean"] for r in valid]),
        "sj_worst_smooth": min(sj_smooth) if sj_smooth else None,
        "smooth_cases": len(smooth),
        "smooth_sj_ok": sum(s >= SJ_GOOD for s in sj_smooth),
        "ep_frac_mean": _mean(ep),
        "ep_frac_max": max(ep) if ep else None,
        "quads": sum(int(r.get("quads") or 0) for r in recs),
        "time_s": sum(float(r.get("time_s") or 0.0) for r in recs),
        "interior_size_median": inner[len(inner) // 2] if inner else None,
        "interior_size_within": sum(abs(v - 1.0) <= 0.2 for v in inner),
        "interior_size_cases": len(inner),
    }


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The suite summary: validity, scaled Jacobian, EPs, guard fallbacks (and Gmsh's)."""
    angles = [r["min_angle"] for r in records]
    out = _side_summary(records, angles)
    kinds: dict[str, int] = {}
    for r in records:
        for k, v in (r.get("fallbacks") or {}).items():
            kinds[k] = kinds.get(k, 0) + v
    out["fallbacks"] = dict(sorted(kinds.items()))
    out["fallbacks_total"] = sum(kinds.values())
    out["steps"] = sum(int(r.get("steps") or 0) for r in records)
    out["failed"] = [r["name"] for r in records if not r.get("valid")]
    if any("gmsh" in r for r in records):
        out["gmsh"] = _side_summary([r.get("gmsh", {}) for r in records], angles)
        out["gmsh"]["failed"] = [r["name"] for r in records if not r.get("gmsh", {}).get("valid")]
    return out

