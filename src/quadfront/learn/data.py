"""Training domains and teacher meshes for supervised learning (paper §3.2).

Domains come in families (``FAMILIES``): the paper's random polygons (N random
points in the unit square, N even in [4, 100], joined in order, a segment that
crosses an earlier one is re-drawn) and a wider set of what users mesh: smooth
curved shapes, plates with holes, orthogonal parts, exterior domains (a box
around a shape) and multi-region domains with shared curves. Every domain is
fixed by ``(seed, index)``; the element size is drawn per domain.

The teacher is Gmsh (``bench.gmsh_peer``, all-quad subdivision route by
default) fixed to quadfront's own seeds, so the boundary the engine sees at
inference is the boundary the teacher meshed. Teacher meshes are cached as
``.npz`` under ``~/.cache/quadfront/teacher`` (or ``--cache``); they never go
into git. ``main(argv)`` is ``quadfront train data``: teacher meshes, replay
and the dataset file, with progress bars.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..domain import Domain, load
from ..errors import QuadfrontError
from ..shapes import paper_polygon
from .teacher import TeacherMesh, parallel

DATA_VERSION = 1
FAMILIES = ("paper", "blob", "holes", "ortho", "exterior", "shared")
#: default share of each family (see ``family_of``): half the paper's polygons, half the wider set
MIX = {"paper": 0.5, "blob": 0.1, "holes": 0.12, "ortho": 0.1, "exterior": 0.08, "shared": 0.1}
MEAN_FLOOR = 0.85     # teacher meshes of a lower mean scaled Jacobian (or any inverted quad) are dropped
QUALITY_FLOOR = 0.2   # a teacher quad below this scaled Jacobian gives no pi_b/pi_c/pi_d row
SHARP_TEACHER = 20.0  # degrees: input corners this sharp allow no good quad (reported apart)


def default_cache() -> Path:
    """``$QUADFRONT_CACHE`` or ``~/.cache/quadfront``."""
    env = os.environ.get("QUADFRONT_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "quadfront"


# ---------------------------------------------------------------- domains


def _blob(rng: np.random.Generator, center=(0.0, 0.0), radius=1.0, m: int | None = None,
          wobble: float = 0.35) -> np.ndarray:
    """A smooth star-shaped closed curve r(t) = R (1 + sum_k a_k cos(k t + phi_k)), CCW."""
    m = m or int(rng.integers(40, 160))
    t = np.linspace(0.0, 2.0 * np.pi, m, endpoint=False)
    r = np.ones(m)
    kmax = int(rng.integers(2, 7))
    for k in range(2, kmax + 1):
        r += wobble * rng.uniform(-1, 1) / k * np.cos(k * t + rng.uniform(0, 2 * np.pi))
    r = np.clip(r, 0.35, None) * radius
    if rng.random() < 0.5:  # ellipse-like stretch
        sx, sy = 1.0, rng.uniform(0.4, 1.0)
    else:
        sx, sy = 1.0, 1.0
    return np.column_stack([center[0] + sx * r * np.cos(t), center[1] + sy * r * np.sin(t)])


def _regular(center, radius, m, phase=0.0) -> np.ndarray:
    t = phase + np.linspace(0.0, 2.0 * np.pi, m, endpoint=False)
    return np.column_stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)])


def _holes_in(rng: np.random.Generator, outer, k: int, rmin: float, rmax: float) -> list:
    """Up to k round or polygonal holes inside the shapely polygon ``outer``, apart from each other."""
    from shapely.geometry import Point, Polygon

    holes, shapes = [], []
    minx, miny, maxx, maxy = outer.bounds
    for _ in range(40 * k):
        if len(holes) >= k:
            break
        r = rng.uniform(rmin, rmax)
        c = (rng.uniform(minx, maxx), rng.uniform(miny, maxy))
        if rng.random() < 0.6:
            ring = _regular(c, r, int(rng.integers(16, 48)), rng.uniform(0, 6.3))
        elif rng.random() < 0.5:
            ring = _regular(c, r, int(rng.integers(3, 7)), rng.uniform(0, 6.3))
        else:
            ring = _blob(rng, c, r, wobble=0.3)
        poly = Polygon(ring)
        if not outer.buffer(-0.6 * r).contains(poly):
            continue
        if any(poly.distance(s) < 0.8 * r for s in shapes):
            continue
        shapes.append(poly)
        holes.append(ring[::-1])
        _ = Point
    return holes


def _orthogonal(rng: np.random.Generator):
    """Union of random grid-aligned rectangles (an L, T, U, stepped part), maybe with slots."""
    from shapely.geometry import box
    from shapely.ops import unary_union

    g = int(rng.integers(3, 7))
    shape = box(0, 0, 1, 1)
    for _ in range(int(rng.integers(1, 5))):
        i, j = rng.integers(0, g, 2)
        w, h = rng.integers(1, g, 2)
        shape = unary_union([shape, box(i / g, j / g, min(i + w, g + 1) / g, min(j + h, g + 1) / g)])
    if rng.random() < 0.5:  # cut a notch
        i, j = rng.integers(0, g, 2)
        cut = box(i / g, j / g, (i + 1) / g, (j + 1) / g)
        shape = shape.difference(cut)
    return shape


def _naca(rng: np.random.Generator, m: int = 60) -> np.ndarray:
    """A symmetric NACA 00xx airfoil of chord 1 (closed blunt trailing edge), CCW."""
    tk = rng.uniform(0.08, 0.2)
    beta = np.linspace(0.0, np.pi, m // 2 + 1)
    x = 0.5 * (1 - np.cos(beta))
    y = 5 * tk * (0.2969 * np.sqrt(x) - 0.126 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1036 * x**4)
    upper = np.column_stack([x[::-1], y[::-1]])[:-1]
    lower = np.column_stack([x, -y])[:-1]
    return np.vstack([upper, lower])[::-1].copy()


def family_of(seed: int, index: int, mix: dict[str, float] | None = None) -> str:
    """The family of domain ``index``: a deterministic draw with the shares of ``mix``."""
    mix = mix or MIX
    names = list(mix)
    p = np.array([mix[k] for k in names], float)
    rng = np.random.default_rng([seed, index, 7])
    return names[int(rng.choice(len(names), p=p / p.sum()))]


def make_domain(family: str, seed: int, index: int) -> tuple[Domain, float]:
    """Domain ``index`` of ``family`` (deterministic in ``(seed, index)``) and its element size."""
    from shapely.affinity import rotate, scale
    from shapely.geometry import LineString, Polygon, box, mapping
    from shapely.ops import split

    for attempt in range(50):
        rng = np.random.default_rng([seed, index, attempt])
        rel = math.exp(rng.uniform(math.log(0.05), math.log(0.12)))
        try:
            if family == "paper":
                src: Any = paper_polygon(rng).tolist()
            elif family == "blob":
                outer = _blob(rng)
                src = [outer.tolist()] + [h.tolist() for h in _holes_in(
                    rng, Polygon(outer), int(rng.integers(0, 2)), 0.1, 0.25)]
            elif family == "holes":
                if rng.random() < 0.5:
                    w, h = 1.0, rng.uniform(0.4, 1.0)
                    outer = np.array([(0, 0), (w, 0), (w, h), (0, h)], float)
                else:
                    outer = _regular((0, 0), 1.0, int(rng.integers(5, 9)), rng.uniform(0, 1))
                k = int(rng.integers(1, 5))
                holes = _holes_in(rng, Polygon(outer), k, 0.05, 0.22 * max(np.ptp(outer, 0)))
                if not holes:
                    continue
                src = [outer.tolist()] + [hh.tolist() for hh in holes]
            elif family == "ortho":
                shp = _orthogonal(rng)
                if shp.geom_type != "Polygon":
                    continue
                shp = rotate(shp, float(rng.choice([0.0, 0.0, rng.uniform(0, 90)])))
                src = shp
            elif family == "exterior":
                foil = _naca(rng) if rng.random() < 0.5 else _blob(rng, radius=0.5)
                if foil[:, 0].min() >= 0.0:
                    foil = foil - [0.5, 0.0]
                inner = rotate(Polygon(foil), float(rng.uniform(-20, 20)), origin=(0, 0))
                bx = box(-1.2, -0.8, 1.2, 0.8) if rng.random() < 0.7 else box(-1, -1, 1, 1)
                src = bx.difference(inner)
            elif family == "shared":
                base = Polygon(_blob(rng, wobble=0.25)) if rng.random() < 0.5 else box(0, 0, 1.5, 1)
                minx, miny, maxx, maxy = base.bounds
                pieces = [base]
                for _cut in range(int(rng.integers(1, 3))):
                    xs = np.linspace(minx - 0.1, maxx + 0.1, 12)
                    amp = rng.uniform(0, 0.15) * (maxy - miny)
                    y0 = rng.uniform(miny + 0.3 * (maxy - miny), maxy - 0.3 * (maxy - miny))
                    ys = y0 + amp * np.sin(rng.uniform(1, 4) * xs + rng.uniform(0, 6))
                    line = LineString(np.column_stack([xs, ys]))
                    if rng.random() < 0.5:
                        line = rotate(line, 90, origin=base.centroid)
                    new = []
                    for p in pieces:
                        new.extend(split(p, line).geoms)
                    pieces = new
                pieces = [p for p in pieces if p.area > 0.05 * base.area]
                if len(pieces) < 2:
                    continue
                src = {"type": "FeatureCollection", "features": [
                    {"type": "Feature", "properties": {},
                     "geometry": json.loads(json.dumps(mapping(p)))} for p in pieces]}
            else:
                raise ValueError(f"unknown domain family {family!r}")
            if family in ("ortho", "exterior") and rng.random() < 0.3:
                src = scale(src, rng.uniform(0.5, 1.0), 1.0)
            dom = load(src)
        except QuadfrontError:
            continue
        xmin, ymin, xmax, ymax = dom.bounds
        return dom, rel * max(xmax - xmin, ymax - ymin)
    raise RuntimeError(f"could not make a {family} domain for seed {seed}, index {index}")


# ---------------------------------------------------------------- teacher


def _sharp_corner_vertices(points: np.ndarray, loops, limit_deg: float) -> set[int]:
    out: set[int] = set()
    for rl in loops:
        for lp in rl:
            p = points[lp]
            a = np.roll(p, 1, 0) - p
            b = np.roll(p, -1, 0) - p
            ang = np.degrees(np.arctan2(b[:, 0] * a[:, 1] - b[:, 1] * a[:, 0],
                                        (a * b).sum(1)) % (2 * np.pi))
            out.update(int(v) for v in lp[ang < limit_deg])
    return out


def teacher_quality(points: np.ndarray, quads: np.ndarray, loops) -> dict[str, float]:
    """Worst / mean scaled Jacobian, the worst away from sharp input corners, and EP fraction."""
    from ..quality import per_quad_scaled_jacobian, report

    sj = per_quad_scaled_jacobian(points, quads)
    sharp = _sharp_corner_vertices(points, loops, SHARP_TEACHER)
    at_sharp = np.isin(quads, list(sharp)).any(1) if sharp else np.zeros(len(quads), bool)
    rest = sj[~at_sharp]
    rep = report(points, quads)
    return {"sj_worst": float(sj.min()), "sj_mean": float(sj.mean()),
            "sj_worst_off_sharp": float(rest.min()) if len(rest) else 1.0,
            "ep_frac": float(rep["ep_frac"]), "quads": int(len(quads))}


def teach(family: str, seed: int, index: int, route: str = "subdivision",
          timeout: float = 60.0) -> TeacherMesh:
    """Make domain ``index`` and mesh it with the Gmsh teacher fixed to quadfront's seeds."""
    from ..bench.gmsh_peer import gmsh_quad_mesh
    from ..seeding import seed as seed_boundary

    dom, size = make_domain(family, seed, index)
    seeds = seed_boundary(dom, size)
    t0 = time.perf_counter()
    if route == "quasi":  # cannot take seeds: only for the route comparison
        pts, quads, info = gmsh_quad_mesh(dom, size, route=route, timeout=timeout)
        n_seeds = 0
    else:
        pts, quads, info = gmsh_quad_mesh(dom, size, route=route, seeds=seeds, timeout=timeout)
        n_seeds = len(seeds.points)
    dt = time.perf_counter() - t0
    q = teacher_quality(pts, quads, seeds.loops if n_seeds else [])
    meta = {"family": family, "seed": seed, "index": index, "route": route, "time_s": dt,
            "triangles": int(info["triangles"]), "gmsh_version": info["gmsh_version"], **q}
    return TeacherMesh(points=pts, quads=quads, region=np.asarray(info["region"], np.int64),
                       n_seeds=n_seeds, loops=seeds.loops, seed_size=np.asarray(seeds.size, float),
                       size=float(size), info=meta)


def accepted(info: dict, mean_floor: float = MEAN_FLOOR) -> bool:
    """The teacher quality floor: all quads, none inverted, mean scaled Jacobian >= mean_floor."""
    return ("error" not in info and info["triangles"] == 0 and info["sj_worst"] > 0.0
            and info["sj_mean"] >= mean_floor)


def _cache_path(cache: Path, family: str, seed: int, index: int, route: str) -> Path:
    return cache / "teacher" / f"v{DATA_VERSION}-{route}-{seed}-{index:05d}-{family}.npz"


def _teach_cached(job: tuple) -> dict:
    """Worker: the cached teacher mesh of one domain (made if missing); a summary dict."""
    family, seed, index, route, cache, timeout = job
    path = _cache_path(Path(cache), family, seed, index, route)
    fail = path.with_suffix(".fail.json")
    if path.exists():
        return {"path": str(path), **TeacherMesh.load(path).info}
    if fail.exists():
        return json.loads(fail.read_text())
    try:
        t = teach(family, seed, index, route, timeout)
    except (QuadfrontError, TimeoutError, RuntimeError) as exc:
        info = {"family": family, "seed": seed, "index": index, "route": route,
                "error": str(exc)[:300]}
        fail.write_text(json.dumps(info))
        return info
    t.save(path)
    return {"path": str(path), **t.info}


def teacher_meshes(n: int, seed: int = 0, route: str = "subdivision", cache: Path | None = None,
                   workers: int = 2, timeout: float = 60.0,
                   mix: dict[str, float] | None = None) -> list[dict]:
    """Teacher meshes of domains 0..n-1 (cached); one summary dict per domain."""
    cache = Path(cache or default_cache())
    (cache / "teacher").mkdir(parents=True, exist_ok=True)
    jobs = [(family_of(seed, i, mix), seed, i, route, str(cache), timeout) for i in range(n)]
    return parallel(_teach_cached, jobs, workers, f"teacher ({route})")


# ---------------------------------------------------------------- dataset command


@dataclass
class DataArgs:
    """Options of ``quadfront train data`` (teacher meshes + replay -> dataset .npz)."""

    domains: int = 600
    """number of training domains (indices 0..domains-1)"""
    seed: int = 0
    """domain seed: domain i is fixed by (seed, i)"""
    route: str = "subdivision"
    """Gmsh teacher route (see bench.gmsh_peer.ROUTES)"""
    mean_floor: float = MEAN_FLOOR
    """teacher meshes with an inverted quad or a lower mean scaled Jacobian are dropped"""
    floor: float = QUALITY_FLOOR
    """teacher quads below this scaled Jacobian give no pi_b / pi_c / pi_d row"""
    workers: int = 2
    """parallel processes for the teacher and the replay"""
    timeout: float = 60.0
    """seconds allowed per teacher mesh"""
    cache: str = ""
    """cache directory (default ~/.cache/quadfront or $QUADFRONT_CACHE)"""
    out: str = ""
    """dataset file (default CACHE/sl-dataset-v{DATA_VERSION}-{seed}-{domains}.npz)"""
    paper_only: bool = False
    """use only the paper's random polygons (no wider family)"""
    compare_routes: int = 0
    """instead of a dataset: mesh this many training domains with every Gmsh route and print
    the quality of each (how the teacher route was chosen)"""


def _parse(argv: Sequence[str] | None, cls: type, prog: str, doc: str) -> Any:
    import dataclasses

    ap = argparse.ArgumentParser(prog=prog, description=doc)
    hints = {f.name: f for f in dataclasses.fields(cls)}
    for name, f in hints.items():
        flag = "--" + name.replace("_", "-")
        default = f.default
        if isinstance(default, bool):
            ap.add_argument(flag, action=argparse.BooleanOptionalAction, default=default)
        else:
            ap.add_argument(flag, type=type(default), default=default)
    ns = ap.parse_args(list(argv) if argv is not None else None)
    return cls(**vars(ns))


def build_dataset(args: DataArgs) -> Path:
    """Teacher meshes (cached, parallel) -> replay (parallel) -> one dataset ``.npz``."""
    from .replay import replay_files, save_dataset

    cache = Path(args.cache) if args.cache else default_cache()
    mix = {"paper": 1.0} if args.paper_only else None
    t0 = time.perf_counter()
    summaries = teacher_meshes(args.domains, args.seed, args.route, cache, args.workers,
                               args.timeout, mix)
    t_teacher = time.perf_counter() - t0
    ok = [s for s in summaries if "error" not in s]
    kept = [s for s in ok if accepted(s, args.mean_floor)]
    by_family: dict[str, list[int]] = {}
    for s in summaries:
        c = by_family.setdefault(s["family"], [0, 0, 0, 0])
        c[0] += 1
        c[1] += "error" not in s
        c[2] += s in kept
        c[3] += s.get("quads", 0) if s in kept else 0
    print(f"teacher: {len(summaries)} domains, {len(ok)} meshed, {len(kept)} above the floor "
          f"(no inverted quad, mean SJ >= {args.mean_floor}) ({t_teacher:.0f} s)")
    for fam, (n, m, k, q) in sorted(by_family.items()):
        print(f"  {fam:9s} domains {n:4d}  meshed {m:4d}  kept {k:4d}  quads {q:7d}")
    t1 = time.perf_counter()
    rows, stats = replay_files([s["path"] for s in kept], args.workers, args.floor)
    t_replay = time.perf_counter() - t1
    out = Path(args.out) if args.out else cache / f"sl-dataset-v{DATA_VERSION}-{args.seed}-{args.domains}.npz"
    summary = {"args": asdict(args), "teacher_time_s": t_teacher, "replay_time_s": t_replay,
               "families": by_family, "domains_kept": len(kept), **stats}
    save_dataset(out, rows, summary)
    print(f"replay: {stats['rows_a']} pi_a rows, {stats['rows_b']} pi_b, {stats['rows_c']} pi_c, "
          f"{stats['rows_d']} pi_d; replayed {stats['replayed_frac']:.1%} of teacher quads "
          f"({t_replay:.0f} s)")
    print(f"dataset: {out}")
    return out


def compare_routes(n: int, seed: int = 0, timeout: float = 30.0,
                   routes: Sequence[str] = ("subdivision", "recombine", "quasi")) -> dict:
    """Teacher quality of each Gmsh route on training domains 0..n-1 (not cached)."""
    table = {}
    for route in routes:
        res = []
        for i in range(n):
            try:
                t = teach(family_of(seed, i), seed, i, route, timeout)
                res.append(t.info)
            except (QuadfrontError, TimeoutError, RuntimeError) as exc:
                res.append({"error": str(exc)})
        ok = [r for r in res if "error" not in r]
        allq = [r for r in ok if r["triangles"] == 0]
        table[route] = {
            "domains": n, "meshed": len(ok), "all_quad": len(allq),
            "valid_all_quad": sum(r["sj_worst"] > 0 for r in allq),
            "above_floor": sum(accepted(r) for r in ok),
            "sj_mean": float(np.mean([r["sj_mean"] for r in ok])) if ok else None,
            "sj_worst_median": float(np.median([r["sj_worst"] for r in ok])) if ok else None,
            "ep_frac": float(np.mean([r["ep_frac"] for r in ok])) if ok else None,
            "time_s": float(np.mean([r["time_s"] for r in ok])) if ok else None}
        print(route, json.dumps(table[route]), flush=True)
    return table


def main(argv: Sequence[str] | None = None) -> int:
    """``quadfront train data``: make the SL dataset (teacher meshes, replay)."""
    args = _parse(argv, DataArgs, "quadfront train data", build_dataset.__doc__ or "")
    if args.compare_routes:
        compare_routes(args.compare_routes, args.seed, args.timeout)
        return 0
    build_dataset(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
