"""Micro-benchmarks: the wall time of the kernels on large inputs, printed beside the budget
each is expected to meet (``quadfront bench micro``). These replace timing asserts in the
tests: a test checks what a kernel computes, this command measures how fast.

    quadfront bench micro                  # every benchmark, best of 3 after a warm-up call
    quadfront bench micro --only smooth_100k,quality_250k --repeat 5

Exit code 0 unless ``--strict`` and a benchmark is over its budget (1).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np


def _grid(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """An nx-by-ny grid of unit counter-clockwise quads on [0, nx] x [0, ny]."""
    x, y = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0))
    pts = np.column_stack([x.ravel(), y.ravel()])
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    v = (j * (nx + 1) + i).ravel()
    return pts, np.column_stack([v, v + 1, v + nx + 2, v + nx + 1])


def _jiggled(n: int, amp: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid with every interior vertex moved by up to ``amp`` (cell units; convex for
    amp < 0.25)."""
    pts, quads = _grid(n, n)
    inner = (pts[:, 0] % n != 0) & (pts[:, 1] % n != 0)
    pts[inner] += np.random.default_rng(seed).uniform(-amp, amp, (int(inner.sum()), 2))
    return pts, quads


def _quality_250k() -> Callable[[], object]:
    from quadfront.quality import report

    pts, quads = _grid(500, 500)
    return lambda: report(pts, quads)


def _validate_200k() -> Callable[[], object]:
    from quadfront.domain import Domain, Region
    from quadfront.validate import check

    pts, quads = _jiggled(450, 0.2, 5)
    dom = Domain(regions=(Region(exterior=np.array([[0.0, 0], [450, 0], [450, 450], [0, 450]])),))
    return lambda: check(pts, quads, dom)


def _smooth_100k() -> Callable[[], object]:
    from quadfront.smoothing import smooth

    pts, quads = _jiggled(316, 0.2)
    return lambda: smooth(pts, quads)


def _seed_1m() -> Callable[[], object]:
    from quadfront.domain import Domain, Region
    from quadfront.seeding import seed

    th = np.linspace(0.0, 2 * np.pi, 100_000, endpoint=False)
    dom = Domain(regions=(Region(exterior=np.c_[np.cos(th), np.sin(th)]),))
    return lambda: seed(dom, 6e-6, max_elements=10**12)


def _load_shared_50k() -> Callable[[], object]:
    from quadfront.domain import load

    x = np.linspace(0.0, 2.0, 50_001)
    curve = np.column_stack([x, 0.5 + 0.15 * np.sin(np.pi * x)])
    lower = np.vstack([[(0.0, 0.0), (2.0, 0.0)], curve[::-1]])
    top = curve + np.random.default_rng(1).normal(scale=1e-13, size=curve.shape)
    upper = np.vstack([top, [(2.0, 1.0), (0.0, 1.0)]])
    return lambda: load([[lower], [upper]])


def _plot_10k() -> Callable[[], object]:
    from quadfront.plot import save_png

    pts, quads = _jiggled(100, 0.2)
    out = Path(tempfile.mkdtemp(prefix="quadfront-micro-")) / "grid.png"
    return lambda: save_png(out, pts, quads, color="quality")


def _mesh_femur_micro_edge() -> Callable[[], object]:
    import shapely

    import quadfront

    q = 16
    parts = [shapely.Point(-0.46, 0.40).buffer(0.38, quad_segs=q),
             shapely.Point(0.46, 0.38).buffer(0.36, quad_segs=q),
             shapely.Polygon([(-0.84, 0.40), (0.82, 0.38), (0.36, 1.05), (-0.36, 1.05)]),
             shapely.box(-0.36, 0.6, 0.36, 1.8)]
    g = shapely.union_all(parts)
    g = g.buffer(0.12, quad_segs=q).buffer(-0.24, quad_segs=q).buffer(0.12, quad_segs=q)
    ring = np.asarray(g.intersection(shapely.box(-2, -2, 2, 1.5)).exterior.coords)[:-1]
    return lambda: quadfront.mesh(ring, 0.03)


# name: (what, budget in seconds (the bound the tests used to assert), setup -> timed call)
BENCHMARKS: dict[str, tuple[str, float, Callable[[], Callable[[], object]]]] = {
    "quality_250k": ("quality.report of a 500 x 500 grid", 2.0, _quality_250k),
    "validate_200k": ("validate.check of a jiggled 450 x 450 grid against its square", 6.0,
                      _validate_200k),
    "smooth_100k": ("smoothing of a jiggled 316 x 316 grid", 2.5, _smooth_100k),
    "seed_1m": ("seeding a 100k-vertex circle into over a million seeds", 10.0, _seed_1m),
    "load_shared_50k": ("domain.load of two regions sharing a 50k-vertex curve", 10.0,
                        _load_shared_50k),
    "plot_10k": ("plot.save_png of a jiggled 100 x 100 grid, colour by quality", 10.0,
                 _plot_10k),
    "mesh_micro_edge": ("quadfront.mesh of an outline with a 1e-6 micro-edge", 5.0,
                        _mesh_femur_micro_edge),
}


def run(names: Sequence[str] | None = None, repeat: int = 3) -> list[dict]:
    """Time each benchmark: a warm-up call (numba compile or cache load), then the best of
    ``repeat`` calls. Records: name, what, best_s, budget_s, over (bool)."""
    out = []
    for name in names or list(BENCHMARKS):
        what, budget, setup = BENCHMARKS[name]
        call = setup()
        call()
        times = []
        for _ in range(max(1, repeat)):
            t0 = time.perf_counter()
            call()
            times.append(time.perf_counter() - t0)
        best = min(times)
        out.append({"name": name, "what": what, "best_s": best, "budget_s": budget,
                    "over": best > budget})
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="quadfront bench micro", description=__doc__.split("\n")[0])
    add_arguments(ap)
    return command(ap.parse_args(argv))


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--only", metavar="NAMES",
                    help=f"only these benchmarks (comma-separated: {', '.join(BENCHMARKS)})")
    ap.add_argument("--repeat", type=int, default=3, help="timed calls; the fastest counts")
    ap.add_argument("--strict", action="store_true", help="exit 1 if one is over its budget")


def command(args: argparse.Namespace) -> int:
    names = args.only.split(",") if args.only else None
    unknown = [n for n in names or [] if n not in BENCHMARKS]
    if unknown:
        import sys

        print(f"error: unknown benchmark {', '.join(unknown)} (one of {', '.join(BENCHMARKS)})",
              file=sys.stderr)
        return 2
    print(f"{'benchmark':18s} {'best s':>8s} {'budget s':>9s}  what")
    over = False
    for r in run(names, args.repeat):
        flag = "  OVER BUDGET" if r["over"] else ""
        over |= r["over"]
        print(f"{r['name']:18s} {r['best_s']:8.3f} {r['budget_s']:9.1f}  {r['what']}{flag}",
              flush=True)
    return 1 if (over and args.strict) else 0


if __name__ == "__main__":
    raise SystemExit(main())
