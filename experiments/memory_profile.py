"""Peak resident memory per step of ``mesh()`` on the ``bench speed`` plate, in one process.

    PYTHONPATH=src python experiments/memory_profile.py --quads 100000 [--cleanup greedy]
        [--no-validate] [--write out.vtu] [--trace] [--json FILE]

The plate (``bench.suites.speed_domain(n)``) is meshed after a warm-up on a tiny domain
(numba's kernels loaded). Each step of ``quadfront.meshing.mesh`` and
``quadfront.improve.pipeline.run`` is wrapped: on entering and leaving a step the kernel's
peak-RSS counter is read (``VmHWM`` of /proc/self/status) and reset (``echo 5 >
/proc/self/clear_refs``), so each row is the highest resident memory the process reached
while in that step (the time in ``mesh()`` between the wrapped steps is its own row). The
rows print RSS before the step (its first call), the step's peak (its inner steps
included; the ``mesh()`` row: the peak between the wrapped steps, its time all of
``mesh()``), and that peak over the quads of the final mesh. ``--trace`` adds tracemalloc's peak of Python-tracked allocations (Python objects and
numpy arrays; not numba's) per step and its top allocation lines (slow: 2-3x).
"""
from __future__ import annotations

import argparse
import inspect
import json
import sys
import time
import tracemalloc
from pathlib import Path


def _status(key: str) -> int:
    """A /proc/self/status field in bytes (kB fields)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    raise KeyError(key)


def _reset_peak() -> None:
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


class Steps:
    """The per-step peaks: a stack of labels, each transition reads and resets the counter."""

    def __init__(self, trace: bool = False):
        self.stack = ["(outside)"]
        self.frames = [[0, 0]]       # per open step: [RSS on entering, peak so far]
        self.calls: list[tuple] = []  # (path, RSS on entering, peak within the call)
        self.rows: dict[str, dict] = {}
        self.order: list[str] = []
        self.trace = trace

    trim = None

    def _close(self) -> None:
        if self.trim is not None:
            self.trim(0)
        label = self.stack[-1]
        row = self._row(label)
        hwm = _status("VmHWM")
        row["peak"] = max(row["peak"], hwm)
        for fr in self.frames:
            fr[1] = max(fr[1], hwm)
        if self.trace:
            row["traced_peak"] = max(row.get("traced_peak", 0), tracemalloc.get_traced_memory()[1])
            tracemalloc.reset_peak()
        _reset_peak()

    def _row(self, label: str) -> dict:
        if label not in self.rows:
            self.rows[label] = {"peak": 0, "rss_before": _status("VmRSS"), "time": 0.0,
                                "calls": 0}
            self.order.append(label)
        return self.rows[label]

    def enter(self, label: str) -> float:
        self._close()
        self.stack.append(label)
        rss = _status("VmRSS")
        self.frames.append([rss, rss])
        row = self._row(label)
        row["calls"] += 1
        if self.trace and "snapshot_before" not in row:
            row["snapshot_before"] = tracemalloc.take_snapshot()
        return time.perf_counter()

    def leave(self, t0: float) -> None:
        label = self.stack[-1]
        self.rows[label]["time"] += time.perf_counter() - t0
        if self.trace and "top" not in self.rows[label]:
            snap = tracemalloc.take_snapshot()
            diff = snap.compare_to(self.rows[label].pop("snapshot_before"), "lineno")
            self.rows[label]["top"] = [str(d) for d in diff[:6]]
        self._close()
        fr = self.frames.pop()
        self.rows[label]["incl"] = max(self.rows[label].get("incl", 0), fr[1])
        self.calls.append((" > ".join(x.strip() for x in self.stack[1:]), fr[0], fr[1]))
        self.stack.pop()

    def wrap(self, owner, name: str, label: str) -> None:
        fn = getattr(owner, name)

        def wrapped(*a, **kw):
            t0 = self.enter(label)
            try:
                return fn(*a, **kw)
            finally:
                self.leave(t0)
        setattr(owner, name, wrapped)


MESH_ROW = "mesh(), between the steps"


def install(steps: Steps, fine: bool = False) -> None:
    from quadfront import meshing
    from quadfront.improve import pipeline

    steps.wrap(meshing, "mesh", MESH_ROW)
    steps.wrap(meshing, "seed", "seeding")
    steps.wrap(meshing, "_mesh_regions", "advancing front + closures")
    steps.wrap(pipeline, "smooth_and_repatch", "smoothing + quality repatches")
    steps.wrap(pipeline, "clean_up", "clean-up")
    steps.wrap(pipeline, "optimize_worst_quads", "max-min SJ pass")
    steps.wrap(pipeline, "raise_squareness", "max-min R^s passes")
    steps.wrap(pipeline, "repatch_squareness", "squareness repatches")
    steps.wrap(meshing, "boundary_distance", "report: boundary distance")
    steps.wrap(meshing.Mesh, "validate", "validation")
    if fine:  # inner steps, each its own row (its parent's row keeps the rest)
        from quadfront.engine import advance, closure
        from quadfront import validate

        from quadfront.improve import learned_cleanup

        for owner, name in ((meshing, "_pieces"), (meshing, "cut_bands"), (meshing, "resolve"),
                            (meshing, "chord_edges"), (meshing, "_boundary"),
                            (meshing, "_place_split_vertices"), (pipeline, "compact"),
                            (pipeline, "smooth"), (pipeline, "improve_worst"),
                            (pipeline, "optimize_worst"), (learned_cleanup, "reduce_eps"),
                            (learned_cleanup, "prepare"), (learned_cleanup, "visit_eps"),
                            (learned_cleanup, "per_quad_scaled_jacobian"),
                            (meshing, "_mesh_region"), (advance, "advance")):
            steps.wrap(owner, name, f"  {owner.__name__.split('.')[-1]}.{name}")
        steps.wrap(advance.F, "new_front", "  engine: new_front")
        steps.wrap(advance, "_result", "  engine: _result")
        steps.wrap(closure, "close_remaining", "  closures")
        for name in [n for n in dir(validate) if n.startswith("_") and not n.startswith("__")
                     and inspect.isfunction(getattr(validate, n))]:
            steps.wrap(validate, name, f"  validate.{name}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quads", type=int, default=100_000)
    ap.add_argument("--cleanup", default="learned")
    ap.add_argument("--no-validate", action="store_true")
    ap.add_argument("--write", default=None, help="also write the mesh to this file")
    ap.add_argument("--trace", action="store_true", help="tracemalloc per step (slow)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--max-elements", type=int, default=None,
                    help="mesh(max_elements=) (its default refuses above 5M quads)")
    ap.add_argument("--trim", action="store_true", help="malloc_trim(0) at each boundary")
    ap.add_argument("--fine", action="store_true", help="rows for inner steps too")
    args = ap.parse_args(argv)

    from quadfront.bench.suites import speed_domain, tiny_domain
    from quadfront import meshing

    tiny, tiny_size = tiny_domain()
    meshing.mesh(tiny, tiny_size, validate=False, cleanup=args.cleanup)  # numba kernels
    domain, size = speed_domain(args.quads)
    steps = Steps(trace=args.trace)
    if args.trim:  # glibc's malloc_trim(0) at every step boundary: what fragmentation costs
        import ctypes
        steps.trim = ctypes.CDLL("libc.so.6").malloc_trim
    install(steps, args.fine)
    base = _status("VmRSS")
    if args.trace:
        tracemalloc.start()
    _reset_peak()
    t0 = time.perf_counter()
    kw = {} if args.max_elements is None else {"max_elements": args.max_elements}
    m = meshing.mesh(domain, size, validate=False, cleanup=args.cleanup, **kw)
    t_mesh = time.perf_counter() - t0
    if not args.no_validate:
        reasons = m.validate()
        if reasons:
            print("INVALID:", reasons[:3])
    if args.write:
        t1 = steps.enter("output writing")
        m.write(args.write)
        steps.leave(t1)
    steps._close()
    n = len(m.quads)
    peak = max(r["peak"] for r in steps.rows.values())
    print(f"{n} quads, {len(m.points)} vertices; mesh() {t_mesh:.1f} s; RSS after warm-up "
          f"{base / 1e6:.0f} MB; peak {peak / 1e6:.0f} MB = {peak / n:.0f} B/quad "
          f"(over the warm-up RSS: {(peak - base) / n:.0f} B/quad); within mesh() "
          f"{steps.rows[MESH_ROW]['incl'] / 1e6:.0f} MB = {steps.rows[MESH_ROW]['incl'] / n:.0f} "
          "B/quad")
    print(f"{'step':44s} {'s':>6s} {'RSS before MB':>13s} {'peak MB':>8s} {'B/quad':>7s}"
          + (f" {'traced MB':>9s}" if args.trace else ""))
    for label in steps.order:
        r = steps.rows[label]
        if label == "(outside)":
            continue
        # the mesh() row: its time is all of mesh(), its peak the one between the wrapped steps
        top = r["peak"] if label == MESH_ROW else r.get("incl", r["peak"])
        line = (f"{label:44s} {r['time']:6.2f} {r['rss_before'] / 1e6:13.0f} "
                f"{top / 1e6:8.0f} {top / n:7.0f}")
        if args.trace:
            line += f" {r.get('traced_peak', 0) / 1e6:9.0f}"
        print(line)
    if args.fine:
        print("the calls that grew the RSS most (path, RSS on entering, peak within, MB):")
        for path, before, top in sorted(steps.calls, key=lambda c: c[1] - c[2])[:14]:
            path = path.replace(MESH_ROW + " > ", "")[-90:]
            print(f"  {path:90s} {before / 1e6:6.0f} {top / 1e6:6.0f}")
    if args.trace:
        for label in steps.order:
            for t in steps.rows[label].get("top", [])[:4]:
                print(f"  {label[:20]:20s} {t}")
    if args.json:
        out = {"quads": n, "base": base, "peak": peak, "time_mesh": t_mesh,
               "steps": {k: {kk: vv for kk, vv in v.items() if kk != "snapshot_before"}
                         for k, v in steps.rows.items()}}
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
