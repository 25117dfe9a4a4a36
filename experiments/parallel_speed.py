"""`quadfront mesh BIG --workers 2` against `--workers 1`, in the same run (docs/benchmarks.md).

    PYTHONPATH=src python experiments/parallel_speed.py [--quads 1000000] [--rounds 2]

The plate with seven holes of `quadfront bench speed`, written to a GeoJSON file and meshed by
the command line, the runs interleaved (1, 2, 2 --validate parts, 1, 2, ...). Each run's wall
time, the CPU time of the process and its workers (``RUSAGE_CHILDREN``), the load average, and
its ``--json`` report (quads, scaled Jacobian, seams). The machine may be shared: the CPU
times say how much of the cores each run had.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from quadfront.bench.suites import speed_domain


def _run(cmd: list[str]) -> dict:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        return {"wall": wall, "error": proc.stderr.strip().splitlines()[-1:]}
    rep = json.loads(proc.stdout)
    keep = ("quads", "sj_mean", "sj_worst", "ep_frac", "boundary_distance", "time_s")
    out = {"wall": round(wall, 2), "cpu": round(cpu, 2), "load": os.getloadavg()[0],
           **{k: rep[k] for k in keep}}
    if "parallel" in rep:
        par = rep["parallel"]
        out.update({k: par[k] for k in ("part_quads", "part_seconds", "part_cpu_seconds",
                                        "seam_vertices", "seam_eps", "seam_sj_worst",
                                        "seam_sj_mean", "validate", "validate_s")})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quads", type=int, default=1_000_000)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    dom, size = speed_domain(args.quads)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp, "plate.geojson")
        src.write_text(json.dumps(dom.to_geojson()))
        base = [sys.executable, "-m", "quadfront", "mesh", str(src), "--size", repr(size),
                "--json"]
        runs = {"1": base + ["--workers", "1"], "2": base + ["--workers", "2"],
                "2 parts": base + ["--workers", "2", "--validate", "parts"]}
        subprocess.run(base[:5] + ["--size", repr(size * 10)], capture_output=True,
                       check=True)  # kernels cached, files in the page cache
        results: dict[str, list] = {k: [] for k in runs}
        for r in range(args.rounds):
            for name, cmd in runs.items():
                rec = _run(cmd)
                results[name].append(rec)
                print(f"round {r} --workers {name}: {json.dumps(rec)}", flush=True)
    one = results["1"]
    for name in ("2", "2 parts"):
        ratios = [b["wall"] / a["wall"] for a, b in zip(one, results[name]) if "error" not in b]
        dsj = [b["sj_mean"] - a["sj_mean"] for a, b in zip(one, results[name]) if "error" not in b]
        print(f"--workers {name} / --workers 1: wall {[round(x, 3) for x in ratios]}, "
              f"mean scaled Jacobian difference {[round(x, 4) for x in dsj]}")


if __name__ == "__main__":
    main()
