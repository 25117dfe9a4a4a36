"""The ``quadfront bench`` subcommand: quality over a suite, throughput and start-up time.

    quadfront bench quality [--suite heldout] [--policy rules] [--jobs N] [--json FILE]
                            [--gmsh | --gmsh-seeds] [--limit N] [--only NAMES]
    quadfront bench speed [--quads 100000] [--policy rules] [--repeat 1]
    quadfront bench speed --heldout [--refine 1,4] [--only NAMES] [--json FILE]
    quadfront bench startup
    quadfront bench fuzz [--n 300] [--seed 1] [--policies rules,sl,rl] [--jobs 2]
    quadfront bench paper [--policies rules,sl,rl] [--no-gmsh] [--size-factor F] [--jobs N]
                          [--json FILE] [--markdown FILE] [--figures DIR]

``quality`` meshes every case of a suite in worker processes (spawned; a case that raises,
hangs past ``--timeout`` or kills its worker is reported as invalid, never fatal), validates
every mesh and prints one row per case and a summary; ``--gmsh`` adds Gmsh's all-quad route
(Frontal-Delaunay for quads + Blossom + subdivision) on the same domain and size, side by
side (``--gmsh-seeds``: on quadfront's boundary seeds, so both share the boundary).
``speed`` times quadfront and Gmsh on the same ~100k-quad domain in one run (``--heldout``:
on every held-out domain, one after the other, ``quadfront.bench.speed``). ``startup``
times the ``quadfront mesh`` command end to end. Output is plain text tables; results are
printed in case order, so the output depends only on the measurements. The cases run in
`quadfront.bench.runner`.

``paper`` meshes the paper's five domains (`quadfront.bench.paper`) with every available
policy and Gmsh's all-quad routes, and prints the paper's Table 2 columns with R_fin.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from quadfront.bench.runner import (
    GMSH_TIMEOUT_S,
    INTERIOR_DEPTH,
    SJ_GOOD,
    SMOOTH_ANGLE_DEG,
    run_cases,
    summarize,
)
from quadfront.bench.suites import SUITES, heldout, small_domain
from quadfront.bench.tables import fmt, pct, table
from quadfront.progress import Ticker

__all__ = ["main"]


def _status(rec: dict[str, Any]) -> str:
    if rec.get("error"):
        return "ERROR"
    return "ok" if rec.get("valid") else "INVALID"


def _summary_text(s: dict[str, Any], label: str = "quadfront") -> list[str]:
    lines = [
        f"{label}: valid {s['valid']}/{s['total']}; {s['quads']} quads in {s['time_s']:.2f} s",
        f"  mean sj_mean (valid meshes): {fmt(s['sj_mean_mean'])}",
        (f"  worst sj_worst, cases with min corner >= {SMOOTH_ANGLE_DEG:g} deg: "
         f"{fmt(s['sj_worst_smooth'])}; sj_worst >= {SJ_GOOD:g} on {s['smooth_sj_ok']} of "
         f"{s['smooth_cases']} such cases (invalid ones count as below)"),
        (f"  ep_frac (valid meshes): mean {fmt(s['ep_frac_mean'], '.2%')}, "
         f"max {fmt(s['ep_frac_max'], '.2%')}"),
        (f"  interior element size / asked (quads {INTERIOR_DEPTH:g} sizes or more from the "
         f"boundary): median {fmt(s.get('interior_size_median'))}, within 20 % on "
         f"{s.get('interior_size_within')} of {s.get('interior_size_cases')} cases"),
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
        row = [r["name"], fmt(r.get("quads"), "d"), fmt(r.get("sj_worst")),
               fmt(r.get("sj_mean")), fmt(pct(r.get("ep_frac")), ".1f"),
               fmt(sum((r.get("fallbacks") or {}).values()) if "fallbacks" in r else None, "d"),
               fmt(r.get("time_s")), _status(r)]
        if with_gmsh:
            g = r.get("gmsh", {})
            row += ["|", _status(g), fmt(g.get("quads"), "d"), fmt(g.get("sj_worst")),
                    fmt(g.get("sj_mean")), fmt(pct(g.get("ep_frac")), ".1f"),
                    fmt(g.get("time_s"))]
        rows.append(row)
    print(table(headers, rows), file=out)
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
    print(f"  guard fallbacks: {total} over {steps} steps ({fmt(_ratio(total, steps), '.2%')})",
          file=out)
    for kind, count in summary["fallbacks"].items():
        print(f"    {kind:32s} {count:8d}  ({fmt(_ratio(count, steps), '.2%')} of steps)",
              file=out)
    if with_gmsh:
        label = "gmsh (subdivision" + (", quadfront's seeds)" if seeds else ")")
        for line in _summary_text(summary["gmsh"], label):
            print(line, file=out)


def _asked(args: argparse.Namespace) -> bool | None:
    """--quiet: no progress at all; --progress: a bar; neither: a bar on a terminal, else lines."""
    return False if args.quiet else (True if args.progress else None)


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
    ticker = Ticker(len(cases) * (2 if gmsh else 1), f"{args.suite} ({args.policy})",
                    unit="mesh", asked=_asked(args))

    def progress(name: str, mesher: str, rec: dict[str, Any]) -> None:
        ticker(f"{name} {mesher}: {_status(rec)}")

    records = run_cases(cases, policy=args.policy, gmsh=gmsh, gmsh_seeds=args.gmsh_seeds,
                        jobs=args.jobs, timeout=args.timeout, progress=progress,
                        cleanup="none" if args.no_cleanup else (args.cleanup or True),
                        weights=args.weights, hold_size=args.hold_size)
    ticker.close()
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
    from quadfront.bench.speed import heldout_speed, plate_speed

    return heldout_speed(args) if args.heldout else plate_speed(args)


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


def _cmd_paper(args: argparse.Namespace) -> int:
    """``quadfront bench paper``: the paper's five domains (Table 2), every quadfront policy and
    Gmsh (`quadfront.bench.paper_run`), printed by `quadfront.bench.paper_report`.

    0 when every quadfront mesh is valid, 1 otherwise, 2 for bad options.
    """
    from quadfront.bench.gmsh_peer import ROUTES
    from quadfront.bench.paper import PAPER_DOMAINS, paper_domain
    from quadfront.bench.paper_report import status_word
    from quadfront.bench.paper_run import GMSH_BOUNDARIES, available_policies, run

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

    ticker: Ticker | None = None

    def progress(done: int, total: int, name: str, label: str, rec: dict[str, Any]) -> None:
        nonlocal ticker
        if ticker is None:
            ticker = Ticker(total, "paper", unit="mesh", asked=_asked(args))
        status = status_word(rec) if not rec.get("error") else f"ERROR {rec['error']}"
        ticker(f"{name} {label}: {status}")

    t0 = time.perf_counter()
    records, meshes = run(specs, policies, size_factor=args.size_factor, gmsh_routes=routes,
                          gmsh_boundaries=boundaries, jobs=args.jobs, timeout=args.timeout,
                          gmsh_timeout=args.gmsh_timeout, progress=progress)
    if ticker is not None:
        ticker.close()
    wall = time.perf_counter() - t0
    extra, comp = _print_paper(records, boundaries, wall)
    _write_paper(args, records, meshes, policies, skipped, routes, boundaries, wall, extra, comp)
    ok = all(q.get("valid") for r in records for q in r["quadfront"].values())
    return 0 if ok else 1


def _print_paper(records: list, boundaries: list, wall: float) -> tuple[list, list]:
    """The paper benchmark's tables on stdout; returns its layer and comparison lines."""
    from quadfront.bench.paper_report import (
        comparison_lines,
        layer_lines,
        problem_lines,
        table_text,
    )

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
    return extra, comp


def _write_paper(args: argparse.Namespace, records: list, meshes: dict, policies: list,
                 skipped: list, routes: list, boundaries: list, wall: float, extra: list,
                 comp: list) -> None:
    """The paper benchmark's --json, --markdown and figure files."""
    from quadfront.bench.paper_report import comparisons, table_markdown, write_figures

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
    q.add_argument("--cleanup", choices=("greedy", "learned", "none"), default=None,
                   help="the topological clean-up (default: mesh's, learned)")
    q.add_argument("--hold-size", action="store_true", help="mesh with --hold-size")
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
    q.add_argument("--quiet", action="store_true", help="no progress on stderr")
    q.add_argument("--progress", action="store_true",
                   help="a progress bar on stderr even when it is not a terminal")
    q.set_defaults(func=_cmd_quality)

    s = sub.add_parser("speed", help="quads per second, quadfront and Gmsh on the same domain")
    s.add_argument("--quads", type=int, default=100_000, help="target quads (default 100000)")
    s.add_argument("--policy", default="rules")
    s.add_argument("--repeat", type=int, default=1, help="quadfront runs; the fastest counts")
    s.add_argument("--heldout", action="store_true",
                   help="the held-out set in this process, domain after domain, quadfront then "
                        "Gmsh on each; totals and their ratio (quadfront.bench.speed)")
    s.add_argument("--refine", default="1", help="with --heldout: each case also at size / "
                   "sqrt(K), comma-separated K (default 1)")
    s.add_argument("--only", metavar="NAMES", help="with --heldout: only these cases")
    s.add_argument("--no-gmsh", action="store_true", help="quadfront only")
    s.add_argument("--json", metavar="FILE", help="with --heldout: write every record")
    s.add_argument("--cleanup", choices=("greedy", "learned", "none"), default=None,
                   help="the topological clean-up (default: mesh's, learned)")
    s.set_defaults(func=_cmd_speed)

    u = sub.add_parser("startup", help="wall time of `quadfront mesh` on a small domain")
    u.add_argument("--quads", type=int, default=1000, help="target quads (default 1000)")
    u.set_defaults(func=_cmd_startup)

    from quadfront.bench import micro

    mi = sub.add_parser("micro", help="wall time of the kernels on large inputs (quality, "
                        "validate, smoothing, seeding, load, plot, mesh) against their budgets")
    micro.add_arguments(mi)
    mi.set_defaults(func=micro.command)

    from quadfront.bench import fuzz

    fz = sub.add_parser("fuzz", help="random valid domains meshed by every policy: valid, "
                        "refused, failed, hung, time per quad, per family")
    fuzz.add_arguments(fz)
    fz.set_defaults(func=fuzz.command)

    from quadfront.bench import embed

    em = sub.add_parser("embed", help="embedded cracks, interfaces and points on seeded cases")
    embed.add_arguments(em)
    em.set_defaults(func=embed.command)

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
    pa.add_argument("--quiet", action="store_true", help="no progress on stderr")
    pa.add_argument("--progress", action="store_true",
                    help="a progress bar on stderr even when it is not a terminal")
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
