"""The ``quadfront bench`` subcommand: quality over a suite, throughput and start-up time.

    quadfront bench quality [--suite heldout] [--policy rules] [--jobs N] [--json FILE]
                            [--gmsh | --gmsh-seeds] [--limit N] [--only NAMES]
    quadfront bench speed [--quads 100000] [--policy rules] [--repeat 1]
    quadfront bench startup
    quadfront bench paper [--policies rules,sl,rl] [--no-gmsh] [--size-factor F] [--jobs N]
                          [--json FILE] [--markdown FILE] [--figures DIR]

``quality`` meshes every case of a suite in worker processes (spawned; a case that raises,
hangs past ``--timeout`` or kills its worker is reported as invalid, never fatal), validates
every mesh and prints one row per case and a summary; ``--gmsh`` adds Gmsh's all-quad route
(Frontal-Delaunay for quads + Blossom + subdivision) on the same domain and size, side by
side (``--gmsh-seeds``: on quadfront's boundary seeds, so both share the boundary).
``speed`` times quadfront and Gmsh on the same ~100k-quad domain in one run. ``startup`` times the ``quadfront mesh`` command end to end. Output is plain text tables;
results are printed in case order, so the output depends only on the measurements.

``paper`` meshes the paper's five domains (`quadfront.bench.paper`) with every available
policy and Gmsh's all-quad routes, and prints the paper's Table 2 columns with R_fin.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from quadfront.bench.suites import SUITES, Case, heldout, small_domain, speed_domain, tiny_domain
from quadfront.domain import min_corner_angle

__all__ = ["Task", "main", "run_cases", "run_gmsh", "run_quadfront", "run_tasks", "summarize"]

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
    keys = ("quads", "vertices", "sj_worst", "sj_mean", "ep_frac", "cep_frac", "angle_min",
            "angle_max", "aspect_worst", "r_fin")
    return {k: rep.get(k) for k in keys}


def _error(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:300]


@dataclass(frozen=True)
class Task:
    """One mesher on one case: ``mesher`` is "quadfront" or "gmsh"."""

    case: Case
    mesher: str
    policy: str = "rules"
    gmsh_seeds: bool = False
    cleanup: bool = True
    weights: str | None = None


def case_record(case: Case) -> dict[str, Any]:
    """What a record says about the case itself (name, tags, size, sharpest corner)."""
    return {"name": case.name, "tags": list(case.tags), "size": case.size,
            "min_angle": min_corner_angle(case.domain)}


def run_quadfront(case: Case, policy: str = "rules", cleanup: bool = True,
                  weights: str | None = None) -> dict[str, Any]:
    """Mesh (unvalidated) then validate one case; a JSON-able record of the numbers.

    ``weights``: a weights ``.npz`` for a learned policy instead of the shipped one.

    Exceptions become ``error`` strings: the engine is allowed to fail, the benchmark is not.
    """
    rec: dict[str, Any] = {"valid": False, "error": None}
    t0 = time.perf_counter()
    try:
        from quadfront.meshing import mesh

        m = mesh(case.domain, case.size, policy=policy, validate=False, cleanup=cleanup,
                 weights=weights)
        rec["wall_s"] = time.perf_counter() - t0
        rec.update(_mesh_numbers(m.points, m.quads, m.info.get("time_s")))
        rec["time_s"] = float(m.info.get("time_s", rec["wall_s"]))
        rec["fallbacks"] = {str(k): int(v) for k, v in m.info.get("fallbacks", {}).items()}
        rec["steps"] = int(sum(m.info.get("type_counts", {}).values()))
        reasons = m.validate()
        rec["valid"] = not reasons
        rec["reasons"] = reasons[:3]
    except Exception as exc:  # noqa: BLE001 - a failing case is a result, not a crash
        rec["error"] = _error(exc)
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
        rec["time_s"] = float(info["time_s"])
        rec["triangles"] = int(info.get("triangles", 0))
        reasons = gmsh_reasons(case.domain, points, quads, fixed, rec["triangles"])
        rec["valid"] = not reasons
        rec["reasons"] = reasons[:3]
    except Exception as exc:  # noqa: BLE001 - includes TimeoutError and Gmsh's own failures
        rec["error"] = _error(exc)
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
    return run_quadfront(task.case, task.policy, task.cleanup, task.weights)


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
            rec = {"valid": False, "error": _error(exc)}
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
              cleanup: bool = True, weights: str | None = None,
              progress: Callable[[str, str, dict[str, Any]], None] | None = None
              ) -> list[dict[str, Any]]:
    """One record per case, in case order: the case, quadfront's numbers, ``gmsh`` (if asked).

    ``progress(case name, mesher, record)`` is called as each task finishes.
    """
    tasks = []
    for case in cases:
        tasks.append(Task(case, "quadfront", policy, cleanup=cleanup, weights=weights))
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


def _fmt(value: Any, spec: str = ".3f") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A plain-text table: first column left-aligned, the others right-aligned."""
    widths = [max(len(h), *(len(r[c]) for r in rows)) if rows else len(h)
              for c, h in enumerate(headers)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(cell.ljust(w) if c == 0 else cell.rjust(w)
                         for c, (cell, w) in enumerate(zip(cells, widths))).rstrip()

    return "\n".join([line(headers), line(["-" * w for w in widths]), *map(line, rows)])


def _status(rec: dict[str, Any]) -> str:
    if rec.get("error"):
        return "ERROR"
    return "ok" if rec.get("valid") else "INVALID"


def _side_summary(recs: Sequence[dict[str, Any]], angles: Sequence[float]) -> dict[str, Any]:
    """Quality numbers over one mesher's records (``angles``: each case's sharpest corner)."""
    valid = [r for r in recs if r.get("valid")]
    smooth = [(r, a) for r, a in zip(recs, angles) if a >= SMOOTH_ANGLE_DEG]
    smooth_valid = [r for r, _ in smooth if r.get("valid")]
    sj_smooth = [r["sj_worst"] for r in smooth_valid]
    ep = [r["ep_frac"] for r in valid]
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


def _summary_text(s: dict[str, Any], label: str = "quadfront") -> list[str]:
    lines = [
        f"{label}: valid {s['valid']}/{s['total']}; {s['quads']} quads in {s['time_s']:.2f} s",
        f"  mean sj_mean (valid meshes): {_fmt(s['sj_mean_mean'])}",
        (f"  worst sj_worst, cases with min corner >= {SMOOTH_ANGLE_DEG:g} deg: "
         f"{_fmt(s['sj_worst_smooth'])}; sj_worst >= {SJ_GOOD:g} on {s['smooth_sj_ok']} of "
         f"{s['smooth_cases']} such cases (invalid ones count as below)"),
        (f"  ep_frac (valid meshes): mean {_fmt(s['ep_frac_mean'], '.2%')}, "
         f"max {_fmt(s['ep_frac_max'], '.2%')}"),
    ]
    if s.get("failed"):
        lines.append(f"  not valid: {', '.join(s['failed'])}")
    return lines


def _print_quality(records: Sequence[dict[str, Any]], summary: dict[str, Any],
                   out: Any, seeds: bool = False) -> None:
    with_gmsh = "gmsh" in summary
    headers = ["case", "quads", "sj_worst", "sj_mean", "ep%", "fallbk", "time_s", "status"]
    if with_gmsh:
        headers += ["|", "gmsh", "g_quads", "g_sj_worst", "g_sj_mean", "g_ep%", "g_time_s"]
    rows = []
    for r in records:
        row = [r["name"], _fmt(r.get("quads"), "d"), _fmt(r.get("sj_worst")),
               _fmt(r.get("sj_mean")), _fmt(_pct(r.get("ep_frac")), ".1f"),
               _fmt(sum((r.get("fallbacks") or {}).values()) if "fallbacks" in r else None, "d"),
               _fmt(r.get("time_s")), _status(r)]
        if with_gmsh:
            g = r.get("gmsh", {})
            row += ["|", _status(g), _fmt(g.get("quads"), "d"), _fmt(g.get("sj_worst")),
                    _fmt(g.get("sj_mean")), _fmt(_pct(g.get("ep_frac")), ".1f"),
                    _fmt(g.get("time_s"))]
        rows.append(row)
    print(_table(headers, rows), file=out)
    problems = [(r["name"], "quadfront", r) for r in records if not r.get("valid")]
    if with_gmsh:
        problems += [(r["name"], "gmsh", r["gmsh"]) for r in records
                     if not r.get("gmsh", {}).get("valid")]
    if problems:
        print("\nproblems:", file=out)
        for name, who, r in problems:
            why = r.get("error") or "; ".join(r.get("reasons") or []) or "unknown"
            print(f"  {name} [{who}]: {why}", file=out)
    print(file=out)
    for line in _summary_text(summary):
        print(line, file=out)
    steps = summary["steps"]
    total = summary["fallbacks_total"]
    print(f"  guard fallbacks: {total} over {steps} steps ({_fmt(_ratio(total, steps), '.2%')})",
          file=out)
    for kind, count in summary["fallbacks"].items():
        print(f"    {kind:32s} {count:8d}  ({_fmt(_ratio(count, steps), '.2%')} of steps)",
              file=out)
    if with_gmsh:
        label = "gmsh (subdivision" + (", quadfront's seeds)" if seeds else ")")
        for line in _summary_text(summary["gmsh"], label):
            print(line, file=out)


def _pct(x: float | None) -> float | None:
    return None if x is None else 100.0 * x


def _ratio(a: float, b: float) -> float | None:
    return a / b if b else None


# --------------------------------------------------------------------------- subcommands


def _cmd_quality(args: argparse.Namespace) -> int:
    suite = SUITES[args.suite]
    names = suite.names()
    if args.only:
        wanted = {w.strip() for w in args.only.split(",") if w.strip()}
        unknown = sorted(wanted - set(names))
        if unknown:
            print(f"error: no case named {', '.join(unknown)} in suite {args.suite}",
                  file=sys.stderr)
            return 2
        names = [n for n in names if n in wanted]
    if args.limit is not None:
        names = names[: max(0, args.limit)]
    if args.weights and (args.policy == "rules" or not Path(args.weights).is_file()):
        print(f"error: --weights {args.weights} needs --policy sl or rl and an existing file",
              file=sys.stderr)
        return 2
    cases = suite.cases(seed=args.seed, names=names)
    gmsh = args.gmsh or args.gmsh_seeds
    peer = ", with gmsh" + (" on quadfront's seeds" if args.gmsh_seeds else "") if gmsh else ""
    weights = f" ({args.weights})" if args.weights else ""
    print(f"suite {args.suite} (seed {args.seed}): {len(cases)} cases, policy {args.policy}"
          f"{weights}, {args.jobs} jobs{peer}", flush=True)
    finished = 0
    n_tasks = len(cases) * (2 if gmsh else 1)

    def progress(name: str, mesher: str, rec: dict[str, Any]) -> None:
        nonlocal finished
        finished += 1
        if not args.quiet:
            print(f"  [{finished}/{n_tasks}] {name} {mesher}: {_status(rec)}", file=sys.stderr,
                  flush=True)

    records = run_cases(cases, policy=args.policy, gmsh=gmsh, gmsh_seeds=args.gmsh_seeds,
                        jobs=args.jobs, timeout=args.timeout, progress=progress,
                        cleanup=not args.no_cleanup, weights=args.weights)
    summary = summarize(records)
    _print_quality(records, summary, sys.stdout, seeds=args.gmsh_seeds)
    if args.json:
        payload = {"suite": args.suite, "seed": args.seed, "policy": args.policy,
                   "weights": args.weights, "gmsh": "seeds" if args.gmsh_seeds else ("domain" if gmsh else None),
                   "cases": records, "summary": summary}
        Path(args.json).write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    return 0


def _cmd_speed(args: argparse.Namespace) -> int:
    from quadfront.meshing import mesh
    from quadfront.validate import check

    domain, size = speed_domain(args.quads)
    tiny, tiny_size = tiny_domain()
    print(f"speed: plate with holes, size {size:.6g} (target {args.quads} quads), "
          f"policy {args.policy}, best of {args.repeat}", flush=True)
    rows = []
    ours: tuple[float, float] | None = None
    try:
        mesh(tiny, tiny_size, policy=args.policy, validate=False)  # numba compilation
        best = None
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            m = mesh(domain, size, policy=args.policy, validate=False)
            wall = time.perf_counter() - t0
            if best is None or m.info["time_s"] < best[0].info["time_s"]:
                best = (m, wall)
        m, wall = best  # type: ignore[misc]
        t0 = time.perf_counter()
        reasons = m.validate()
        check_s = time.perf_counter() - t0
        n = len(m.quads)
        ours = (n / m.info["time_s"], n / wall)
        rows.append(["quadfront", str(n), _fmt(m.info["time_s"]), f"{ours[0]:.0f}",
                     _fmt(wall), f"{ours[1]:.0f}", "yes" if not reasons else "NO"])
        if reasons:
            print(f"quadfront mesh invalid: {'; '.join(reasons[:3])}")
        print(f"quadfront validation took {check_s:.2f} s (not timed)")
    except Exception as exc:  # noqa: BLE001 - report, never crash
        print(f"quadfront failed: {_error(exc)}")
        rows.append(["quadfront", "-", "-", "-", "-", "-", "ERROR"])

    theirs: tuple[float, float] | None = None
    from quadfront.bench.gmsh_peer import gmsh_available, gmsh_quad_mesh

    if gmsh_available():
        try:
            gmsh_quad_mesh(tiny, tiny_size)  # load the library, first-call costs
            t0 = time.perf_counter()
            points, quads, info = gmsh_quad_mesh(domain, size)
            wall = time.perf_counter() - t0
            reasons = check(points, quads, domain)
            if info.get("triangles"):
                reasons.insert(0, f"{info['triangles']} triangles left")
            n = len(quads)
            theirs = (n / info["time_s"], n / wall)
            rows.append(["gmsh subdivision", str(n), _fmt(info["time_s"]), f"{theirs[0]:.0f}",
                         _fmt(wall), f"{theirs[1]:.0f}", "yes" if not reasons else "NO"])
            if reasons:
                print(f"gmsh mesh invalid: {'; '.join(reasons[:3])}")
        except Exception as exc:  # noqa: BLE001
            print(f"gmsh failed: {_error(exc)}")
            rows.append(["gmsh subdivision", "-", "-", "-", "-", "-", "ERROR"])
    else:
        print("gmsh is not installed: no comparison")
    print(_table(["mesher", "quads", "time_s", "quads/s", "wall_s", "quads/s(wall)", "valid"],
                 rows))
    if ours and theirs:
        print(f"ratio quadfront/gmsh: {ours[0] / theirs[0]:.2f}x by meshing time, "
              f"{ours[1] / theirs[1]:.2f}x by wall time")
    return 0 if ours else 1


def _cli_command() -> list[str]:
    """How to run the ``quadfront`` command: the installed script, else the module."""
    script = Path(sys.executable).with_name("quadfront")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "quadfront"]


def _cmd_startup(args: argparse.Namespace) -> int:
    domain, size = small_domain(args.quads)
    package_root = str(Path(__file__).resolve().parents[2])
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    with tempfile.TemporaryDirectory(prefix="quadfront-startup-") as tmp:
        src = Path(tmp, "domain.geojson")
        src.write_text(json.dumps(domain.to_geojson()), encoding="utf-8")
        cmd = [*_cli_command(), "mesh", str(src), "--size", repr(size), "-o",
               str(Path(tmp, "x.vtu"))]
        print(f"startup: quadfront mesh DOMAIN --size {size:.6g} -o OUT.vtu "
              f"(plate with holes, ~{args.quads} quads; {' '.join(cmd[:-6])})")
        times = []
        for run in (1, 2):
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True,
                                  stdin=subprocess.DEVNULL, check=False)
            times.append(time.perf_counter() - t0)
            if proc.returncode != 0:
                last = (proc.stderr.strip().splitlines() or [f"exit code {proc.returncode}"])[-1]
                print(f"run {run} failed (exit code {proc.returncode}): {last}")
                return 1
            print(f"run {run}: {times[-1]:.2f} s wall  | {proc.stdout.strip()[:120]}")
    print(f"startup (second run, end to end): {times[1]:.2f} s")
    return 0


LAYER_CASES = ("airfoil_3_element", "annulus", "slot_hole_w2h", "glyph_B", "coastline")


def _cmd_layers(args: argparse.Namespace) -> int:
    """Boundary layers on held-out domains with holes: validity, first height and growth."""
    from quadfront.meshing import mesh

    cases = heldout(seed=args.seed, names=list(LAYER_CASES))
    print(f"layers on holes: T = size / {args.t_ratio:g}, G = {args.growth:g} "
          "(targets: first height within 5 % of T, growth within 10 % of G, medians)")
    print(f"{'case':20s} {'N':>3s} {'valid':>5s} {'h/T':>6s} {'growth':>7s} {'target':>6s} "
          f"{'EPs+':>5s} {'aspect':>14s} {'worst SJ':>12s} {'warnings':>8s}")
    misses = invalid = 0
    worst_sj = 1.0
    for c in cases:
        for n in args.layers:
            t = c.size / args.t_ratio
            m = mesh(c.domain, size=c.size, boundary_layers=n, bl_thickness=t,
                     bl_growth=args.growth, bl_on="holes", validate=False)
            ok = not m.validate()
            invalid += not ok
            i = m.info
            hit = abs(i["layer_first_height"] - t) <= 0.05 * t and (
                n == 1 or abs(i["layer_growth"] - args.growth) <= 0.1 * args.growth)
            misses += not hit
            q = m.quality()
            worst_sj = min(worst_sj, q["sj_worst"])
            aspect = f"{i['aspect_worst_without_layers']:.3g}->{q['aspect_worst']:.3g}"
            sj = f"{i['sj_worst_without_layers']:.2f}->{q['sj_worst']:.2f}"
            print(f"{c.name:20s} {n:3d} {'yes' if ok else 'NO':>5s} "
                  f"{i['layer_first_height'] / t:6.3f} {i['layer_growth']:7.3f} "
                  f"{'ok' if hit else 'MISS':>6s} {i['layer_eps_added']:5d} {aspect:>14s} "
                  f"{sj:>12s} {i['layer_warnings']:8d}")
    total = len(cases) * len(args.layers)
    print(f"valid {total - invalid}/{total}; height and growth on target {total - misses}/{total}; "
          f"worst scaled Jacobian {worst_sj:.2f}")
    return 0 if invalid == 0 else 1


def _cmd_paper(args: argparse.Namespace) -> int:
    """The paper's five domains (Table 2), every quadfront policy and Gmsh: see bench.paper."""
    from quadfront.bench.paper import command

    return command(args)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quadfront bench",
                                     description="Benchmarks of quadfront, side by side with Gmsh.")
    sub = parser.add_subparsers(dest="command", required=True)

    q = sub.add_parser("quality", help="mesh and validate every case of a suite")
    q.add_argument("--suite", default="heldout", choices=sorted(SUITES))
    q.add_argument("--seed", type=int, default=12345, help="seed of the suite's generators")
    q.add_argument("--policy", default="rules")
    q.add_argument("--weights", metavar="NPZ",
                   help="weights file of a learned policy (e.g. a `train rl --out`) instead of "
                        "the shipped one; with --policy sl or rl")
    q.add_argument("--no-cleanup", action="store_true",
                   help="mesh without the topological clean-up of extraordinary points")
    q.add_argument("--jobs", type=int, default=2,
                   help="worker processes (0: run in this process, no timeout)")
    q.add_argument("--json", metavar="FILE", help="also write every record and the summary")
    q.add_argument("--gmsh", action="store_true",
                   help="also mesh each case with Gmsh's all-quad route (timeout 120 s)")
    q.add_argument("--gmsh-seeds", action="store_true",
                   help="like --gmsh, giving Gmsh quadfront's boundary seeds (same boundary)")
    q.add_argument("--limit", type=int, help="only the first N cases")
    q.add_argument("--only", metavar="NAMES", help="only these cases (comma-separated)")
    q.add_argument("--timeout", type=float, default=120.0,
                   help="seconds per quadfront mesh before it counts as failed (default 120)")
    q.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    q.set_defaults(func=_cmd_quality)

    s = sub.add_parser("speed", help="quads per second, quadfront and Gmsh on the same domain")
    s.add_argument("--quads", type=int, default=100_000, help="target quads (default 100000)")
    s.add_argument("--policy", default="rules")
    s.add_argument("--repeat", type=int, default=1, help="quadfront runs; the fastest counts")
    s.set_defaults(func=_cmd_speed)

    u = sub.add_parser("startup", help="wall time of `quadfront mesh` on a small domain")
    u.add_argument("--quads", type=int, default=1000, help="target quads (default 1000)")
    u.set_defaults(func=_cmd_startup)

    from quadfront.bench import micro

    mi = sub.add_parser("micro", help="wall time of the kernels on large inputs (quality, "
                        "validate, smoothing, seeding, load, plot, mesh) against their budgets")
    micro.add_arguments(mi)
    mi.set_defaults(func=micro.command)

    la = sub.add_parser("layers", help="boundary layers on held-out domains with holes")
    la.add_argument("--layers", type=int, nargs="+", default=[1, 3, 6, 10])
    la.add_argument("--t-ratio", type=float, default=40.0, help="T = size / this (default 40)")
    la.add_argument("--growth", type=float, default=1.2)
    la.add_argument("--seed", type=int, default=12345)
    la.set_defaults(func=_cmd_layers)

    pa = sub.add_parser("paper", help="the paper's five domains (its Table 2): every quadfront "
                        "policy and Gmsh, figures")
    pa.add_argument("--policies", default="rules,sl,rl",
                    help="quadfront policies, comma-separated (default rules,sl,rl; one that "
                         "is not available is skipped with a line saying why)")
    pa.add_argument("--domains", metavar="NAMES",
                    help="only these domains: curve, cmu_logo, knee, airfoil, lake")
    pa.add_argument("--size-factor", type=float, default=1.0,
                    help="multiply every domain's element size (e.g. 3 for a quick run)")
    pa.add_argument("--no-gmsh", action="store_true", help="quadfront only")
    pa.add_argument("--gmsh-routes", default="subdivision,recombine",
                    help="Gmsh routes tried (best valid all-quad one by R_fin is reported; "
                         "default subdivision,recombine; quasi is slow)")
    pa.add_argument("--gmsh-boundary", choices=("domain", "seeds", "both"), default="both",
                    help="Gmsh on the domain's own boundary, on quadfront's seeds, or both "
                         "(default)")
    pa.add_argument("--gmsh-timeout", type=float, default=GMSH_TIMEOUT_S,
                    help=f"seconds per Gmsh run (default {GMSH_TIMEOUT_S:g})")
    pa.add_argument("--timeout", type=float, default=300.0,
                    help="seconds per quadfront task before it counts as failed (default 300)")
    pa.add_argument("--jobs", type=int, default=1,
                    help="worker processes (default 1: meshers timed one at a time; "
                         "0: in this process, no timeout)")
    pa.add_argument("--json", metavar="PATH", help="write every record as JSON")
    pa.add_argument("--markdown", metavar="PATH", help="write the table as Markdown")
    pa.add_argument("--figures", metavar="DIR", default="docs/img/paper",
                    help="one PNG per domain here (default docs/img/paper)")
    pa.add_argument("--no-figures", action="store_true", help="write no figures")
    pa.add_argument("--figure-policy", default="auto",
                    help="policy drawn (default auto: rl if it ran, else the best R_fin)")
    pa.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    pa.set_defaults(func=_cmd_paper)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``quadfront bench ARGS``; returns the exit code."""
    argv = list(argv) if argv is not None else sys.argv[1:]
    args = _parser().parse_args(argv)
    args.argv = argv
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
