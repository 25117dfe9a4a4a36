"""``quadfront bench speed``: meshing throughput, quadfront beside Gmsh in the same run.

    quadfront bench speed [--quads 100000] [--policy P] [--repeat N] [--no-gmsh]
    quadfront bench speed --heldout [--refine 1,4] [--only NAMES] [--policy P] [--json FILE]

``plate_speed`` meshes a plate with seven holes (``bench.suites.speed_domain``) of about
``--quads`` quads with both meshers after a warm-up; it prints the meshing time (quadfront's
``Mesh.info["time_s"]``, Gmsh's own) and the wall time of each call, quadfront's CPU seconds
and the process's peak resident memory.

``heldout_speed``: every held-out case (``bench.suites.heldout``) is meshed in this process, domain after
domain, first by quadfront (``mesh(..., validate=False)``, timed; the validator runs after,
untimed, its total printed), then by Gmsh's all-quad route (Frontal-Delaunay for quads,
Blossom, subdivision; ``bench.gmsh_peer.gmsh_quad_mesh``) on the same domain and size. Both
are warmed up first on a tiny domain (numba's cached kernels loaded, the Gmsh library
initialised). ``--refine K`` meshes each case at its size divided by sqrt(K) too (about K
times the quads). Times are wall seconds of each call, and the process's CPU seconds
(steadier when other jobs share the machine). The totals are quads over seconds summed over
every case that both meshers meshed, and their ratio; a line per size band (quadfront's quad
count) follows. Each mesher makes its own number of quads for the same size (Gmsh keeps
every input vertex of a densely traced outline), so the rate, quads per second, is the
figure compared; the median of the per-domain ratios is printed too (one large domain weighs
less in it).
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from quadfront.bench.runner import error_text
from quadfront.bench.suites import heldout, speed_domain, tiny_domain
from quadfront.bench.tables import fmt, table

__all__ = ["BANDS", "heldout_speed", "plate_speed"]

BANDS = ((0, 1_000), (1_000, 10_000), (10_000, 100_000), (100_000, 10**9))
"""Size bands (quadfront quads, low inclusive) of the per-band totals."""


def _rate(quads: int, seconds: float) -> float:
    return quads / seconds if seconds > 0 else 0.0


def _peak_rss_mb() -> float:
    """Peak resident memory of this process (MB; 0 where ``resource`` is missing)."""
    try:
        import resource
    except ImportError:   # not on Windows
        return 0.0
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / 1024.0 if sys.platform != "darwin" else kb / 2**20


def plate_speed(args: argparse.Namespace) -> int:
    """``quadfront bench speed``: quadfront and Gmsh on the same plate with holes."""
    from quadfront.meshing import mesh
    from quadfront.validate import check

    domain, size = speed_domain(args.quads)
    tiny, tiny_size = tiny_domain()
    print(f"speed: plate with holes, size {size:.6g} (target {args.quads} quads), "
          f"policy {args.policy}, best of {args.repeat}", flush=True)
    rows = []
    ours: tuple[float, float] | None = None
    try:
        mesh(tiny, tiny_size, policy=args.policy, validate=False, cleanup=_cleanup(args))  # numba
        best = None
        for _ in range(max(1, args.repeat)):
            t0, c0 = time.perf_counter(), time.process_time()
            m = mesh(domain, size, policy=args.policy, validate=False, cleanup=_cleanup(args),
                     max_elements=max(5_000_000, 2 * args.quads))  # --quads 10000000 too
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            if best is None or m.info["time_s"] < best[0].info["time_s"]:
                best = (m, wall, cpu)
        m, wall, cpu = best  # type: ignore[misc]
        t0 = time.perf_counter()
        reasons = m.validate()
        check_s = time.perf_counter() - t0
        n = len(m.quads)
        ours = (n / m.info["time_s"], n / wall)
        rows.append(["quadfront", str(n), fmt(m.info["time_s"]), f"{ours[0]:.0f}",
                     fmt(wall), f"{ours[1]:.0f}", "yes" if not reasons else "NO"])
        if reasons:
            print(f"quadfront mesh invalid: {'; '.join(reasons[:3])}")
        print(f"quadfront validation took {check_s:.2f} s (not timed); meshing took {cpu:.2f} s "
              f"of CPU ({n / cpu:.0f} quads/s); peak RSS of this process {_peak_rss_mb():.0f} MB")
    except Exception as exc:  # noqa: BLE001 - report, never crash
        print(f"quadfront failed: {error_text(exc)}")
        rows.append(["quadfront", "-", "-", "-", "-", "-", "ERROR"])

    theirs: tuple[float, float] | None = None
    from quadfront.bench.gmsh_peer import gmsh_available, gmsh_quad_mesh

    if args.no_gmsh:
        print("--no-gmsh: no comparison")
    elif gmsh_available():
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
            rows.append(["gmsh subdivision", str(n), fmt(info["time_s"]), f"{theirs[0]:.0f}",
                         fmt(wall), f"{theirs[1]:.0f}", "yes" if not reasons else "NO"])
            if reasons:
                print(f"gmsh mesh invalid: {'; '.join(reasons[:3])}")
        except Exception as exc:  # noqa: BLE001
            print(f"gmsh failed: {error_text(exc)}")
            rows.append(["gmsh subdivision", "-", "-", "-", "-", "-", "ERROR"])
    else:
        print("gmsh is not installed: no comparison")
    print(table(["mesher", "quads", "time_s", "quads/s", "wall_s", "quads/s(wall)", "valid"],
                 rows))
    if ours and theirs:
        print(f"ratio quadfront/gmsh: {ours[0] / theirs[0]:.2f}x by meshing time, "
              f"{ours[1] / theirs[1]:.2f}x by wall time")
    return 0 if ours else 1


def heldout_speed(args: argparse.Namespace) -> int:
    """Run the held-out throughput comparison; prints per-case rows and the totals."""
    from quadfront.bench.gmsh_peer import gmsh_available, gmsh_quad_mesh
    from quadfront.meshing import mesh

    refine = [float(x) for x in str(args.refine).split(",") if x.strip()]
    names = args.only.split(",") if args.only else None
    cases = heldout(names=names)
    gmsh = gmsh_available() and not args.no_gmsh
    tiny, tiny_size = tiny_domain()
    mesh(tiny, tiny_size, policy=args.policy, validate=False, cleanup=_cleanup(args))  # kernels
    if gmsh:
        gmsh_quad_mesh(tiny, tiny_size)                          # library initialised
    print(f"speed on the held-out set: {len(cases)} domains x refine {args.refine}, "
          f"policy {args.policy}, in this process, one domain after the other"
          + ("" if gmsh else " (no Gmsh)"), flush=True)
    records: list[dict[str, Any]] = []
    for k in refine:
        for c in cases:
            size = c.size / k ** 0.5
            rec: dict[str, Any] = {"case": c.name, "refine": k, "size": size}
            try:
                t0, c0 = time.perf_counter(), time.process_time()
                m = mesh(c.domain, size, policy=args.policy, validate=False,
                         cleanup=_cleanup(args))
                rec["qf_s"] = time.perf_counter() - t0
                rec["qf_cpu_s"] = time.process_time() - c0
                rec["qf_quads"] = len(m.quads)
                t0 = time.perf_counter()
                rec["qf_valid"] = not m.validate()
                rec["validate_s"] = time.perf_counter() - t0
            except Exception as exc:  # noqa: BLE001 - report, never crash
                rec["qf_error"] = error_text(exc)
            if gmsh:
                try:
                    t0, c0 = time.perf_counter(), time.process_time()
                    _p, quads, info = gmsh_quad_mesh(c.domain, size)
                    rec["gmsh_s"] = time.perf_counter() - t0
                    rec["gmsh_cpu_s"] = time.process_time() - c0
                    rec["gmsh_quads"] = len(quads)
                    rec["gmsh_all_quad"] = bool(info.get("all_quad"))
                except Exception as exc:  # noqa: BLE001
                    rec["gmsh_error"] = error_text(exc)
            records.append(rec)
            print(_row_text(rec), flush=True)
    summary = _summary(records, gmsh)
    for line in summary["lines"]:
        print(line)
    if args.json:
        Path(args.json).write_text(json.dumps({"policy": args.policy, "refine": refine,
                                               "cases": records,
                                               "totals": summary["totals"]}, indent=1) + "\n",
                                   encoding="utf-8")
        print(f"wrote {args.json}")
    return 0 if all("qf_error" not in r for r in records) else 1


def _row_text(r: dict[str, Any]) -> str:
    qf = (f"{r['qf_quads']:8d} {r['qf_s']:7.3f} s {_rate(r['qf_quads'], r['qf_s']):8.0f}/s"
          f"{'' if r['qf_valid'] else ' INVALID'}") if "qf_s" in r else f"ERROR {r['qf_error']}"
    if "gmsh_s" in r:
        rate = _rate(r["gmsh_quads"], r["gmsh_s"])
        g = f"{r['gmsh_quads']:8d} {r['gmsh_s']:7.3f} s {rate:8.0f}/s"
    elif "gmsh_error" in r:
        g = f"ERROR {r['gmsh_error']}"
    else:
        g = "-"
    return f"{r['case']:22s} x{r['refine']:<4g} quadfront {qf} | gmsh {g}"


def _summary(records: list[dict[str, Any]], gmsh: bool) -> dict[str, Any]:
    both = [r for r in records if "qf_s" in r and (not gmsh or "gmsh_s" in r)]
    rows, totals = [], {}
    groups = [("all", both)] + [(f"{lo}-{hi if hi < 10**9 else 'up'} quads",
                                 [r for r in both if lo <= r["qf_quads"] < hi])
                                for lo, hi in BANDS]
    for label, rs in groups:
        if not rs:
            continue
        qn, qs = sum(r["qf_quads"] for r in rs), sum(r["qf_s"] for r in rs)
        row = [label, str(len(rs)), str(qn), f"{qs:.2f}", f"{_rate(qn, qs):.0f}"]
        tot = {"domains": len(rs), "qf_quads": qn, "qf_s": qs, "qf_rate": _rate(qn, qs)}
        if gmsh:
            gn, gs = sum(r["gmsh_quads"] for r in rs), sum(r["gmsh_s"] for r in rs)
            ratio = _rate(qn, qs) / _rate(gn, gs) if gn else 0.0
            row += [str(gn), f"{gs:.2f}", f"{_rate(gn, gs):.0f}", f"{ratio:.2f}x"]
            tot.update(gmsh_quads=gn, gmsh_s=gs, gmsh_rate=_rate(gn, gs), ratio=ratio)
        rows.append(row)
        totals[label] = tot
    head = ["domains (by quadfront quads)", "n", "quadfront quads", "s", "quads/s"]
    if gmsh:
        head += ["gmsh quads", "s", "quads/s", "ratio"]
    invalid = [r["case"] for r in records if "qf_s" in r and not r["qf_valid"]]
    lines = [table(head, rows),
             f"quadfront valid {sum(1 for r in records if r.get('qf_valid'))}/{len(records)}"
             + (f" (invalid: {', '.join(invalid)})" if invalid else "")
             + f"; the validator took {sum(r.get('validate_s', 0.0) for r in records):.2f} s "
               "more (not timed)"]
    if gmsh and "all" in totals:
        t = totals["all"]
        per = sorted(_rate(r["qf_quads"], r["qf_s"]) / _rate(r["gmsh_quads"], r["gmsh_s"])
                     for r in both if r["gmsh_quads"] and r["gmsh_s"] > 0)
        t["ratio_median"] = statistics.median(per) if per else 0.0
        lines.append(f"total: quadfront {t['qf_rate']:.0f} quads/s, gmsh {t['gmsh_rate']:.0f} "
                     f"quads/s, ratio quadfront/gmsh {t['ratio']:.2f}x (median over the domains "
                     f"{t['ratio_median']:.2f}x)")
        qc, gc = sum(r["qf_cpu_s"] for r in both), sum(r["gmsh_cpu_s"] for r in both)
        t.update(qf_cpu_s=qc, gmsh_cpu_s=gc,
                 ratio_cpu=_rate(t["qf_quads"], qc) / _rate(t["gmsh_quads"], gc) if gc else 0.0)
        qr, gr = _rate(t["qf_quads"], qc), _rate(t["gmsh_quads"], gc)
        lines.append(f"by CPU time of this process (steadier on a shared machine): quadfront "
                     f"{qr:.0f} quads/s, gmsh {gr:.0f} quads/s, ratio {t['ratio_cpu']:.2f}x")
    return {"lines": lines, "totals": totals}


def _cleanup(args) -> str | bool:
    """``--cleanup`` (True: ``mesh()``'s default)."""
    return args.cleanup or True
