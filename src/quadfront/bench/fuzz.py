"""Random valid domains and the ``quadfront bench fuzz`` command that meshes them.

    quadfront bench fuzz [--n 300] [--seed 1] [--policies rules,sl,rl] [--jobs 2]
                         [--timeout 60] [--families star,rects,...] [--touching]
                         [--save-failures DIR]

The families (`FAMILIES`; each ``build(rng)`` returns the regions as shapely polygons, in a
unit-ish frame): star polygons with holes, unions of rectangles, buffered random walks, boxes
split into conformal regions (regions sharing curves, an inclusion), necked shapes.
`sample` places one at a random scale (1e-6 to 1e7 across) and offset (up to 1e4 times its
size from the origin, so the coordinates keep 12 significant digits of the shape) and picks
an element size giving a few hundred quads. Every domain is OGC-valid with its rings apart
(no ring touches another or itself); ``touching`` (``--touching``) adds a family whose holes
touch the shell or each other at single points.

The command meshes each domain with each policy in a worker process under a time limit and
counts: valid, refused (a `quadfront.errors.QuadfrontError` on a valid input), failed (any
other exception, summarised by type and place, or a mesh the project's validator rejects or
whose area is off the domain's by more than `AREA_RTOL`) and hung (past the time limit;
counted as failures), with the time per quad and the boundary deviation (densified Hausdorff
distance between the mesh's and the domain's boundaries, in element sizes), per family. The
exit code is 1 when any input was refused, failed or hung. The property-based tests
(tests/test_fuzz.py) draw from the same families.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
import traceback
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
import shapely.affinity
import shapely.geometry
from shapely.geometry import LineString, Point, Polygon, box
from shapely.geometry.base import BaseGeometry

__all__ = ["AREA_RTOL", "FAMILIES", "Sample", "boundary_deviation", "command", "sample",
           "samples", "to_geojson"]

AREA_RTOL = 5e-3
"""A mesh whose area differs from the domain's by more than this fraction is a failure."""
TARGET_QUADS = (150.0, 450.0)
"""The element size gives about this many quads (uniform in the range)."""
LOG_SCALE = (-6.0, 7.0)
"""The domain's size is 10**U(LOG_SCALE)."""
COARSE_SHARE = 0.15
"""This share of the samples gets an element size near the domain's (2 to 30 quads' worth)."""
MAX_OFFSET = 1e4
"""The offset from the origin is up to this many times the domain's size."""
_TRIES = 50


# --------------------------------------------------------------------------- validity


def rings_apart(regions: Sequence[Polygon]) -> bool:
    """True when every region is a valid polygon whose rings are simple and pairwise apart
    (no hole touches the shell or another hole, no ring touches itself) and different
    regions meet only along shared curves (no overlap)."""
    for poly in regions:
        if not isinstance(poly, Polygon) or poly.is_empty or not poly.is_valid:
            return False
        rings = [poly.exterior, *poly.interiors]
        if not all(r.is_simple for r in rings):
            return False
        for i in range(len(rings)):
            for j in range(i + 1, len(rings)):
                if rings[i].intersects(rings[j]):
                    return False
    for i in range(len(regions)):
        for j in range(i + 1, len(regions)):
            common = regions[i].intersection(regions[j]).area
            if common > 1e-9 * min(regions[i].area, regions[j].area):
                return False
    return True


def _parts(geom: BaseGeometry) -> list[Polygon]:
    """The polygons of ``geom`` (a Polygon or a collection of them)."""
    if isinstance(geom, Polygon):
        return [geom]
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon)]


def _apart_from_each_other(parts: list[Polygon], gap: float) -> bool:
    return all(parts[i].distance(parts[j]) > gap
               for i in range(len(parts)) for j in range(i + 1, len(parts)))


# --------------------------------------------------------------------------- families


def _star_ring(rng: np.random.Generator, n: int, center: Sequence[float], r_min: float,
               r_max: float) -> np.ndarray:
    """A star-shaped ring (simple by construction): radii at jittered increasing angles."""
    k = np.arange(n)
    theta = 2 * math.pi * (k + rng.uniform(-0.4, 0.4, n)) / n + rng.uniform(0, 2 * math.pi)
    r = rng.uniform(r_min, r_max, n)
    return np.column_stack([center[0] + r * np.cos(theta), center[1] + r * np.sin(theta)])


def star(rng: np.random.Generator) -> list[Polygon]:
    """A star polygon with 0-4 holes (small star polygons or circles) kept off the shell."""
    shell = Polygon(_star_ring(rng, int(rng.integers(5, 60)), (0.0, 0.0),
                               10 ** rng.uniform(-1.3, -0.2), 1.0))
    gap = 10 ** rng.uniform(-3, -1)
    holes: list[Polygon] = []
    inner = shell.buffer(-gap)
    for _ in range(_TRIES):
        if len(holes) >= int(rng.integers(0, 5)) or inner.is_empty:
            break
        c = rng.uniform(-0.7, 0.7, 2)
        rad = 10 ** rng.uniform(-2.5, -0.7)
        if rng.random() < 0.5:
            hole = Point(c).buffer(rad, quad_segs=int(rng.integers(2, 12)))
        else:
            hole = Polygon(_star_ring(rng, int(rng.integers(3, 12)), c, 0.3 * rad, rad))
        if inner.contains(hole) and all(hole.distance(h) > gap for h in holes):
            holes.append(hole)
    return [Polygon(shell.exterior, [h.exterior.coords for h in holes])]


def rects(rng: np.random.Generator) -> list[Polygon]:
    """The union of 2-7 rectangles (rotated or not); disjoint pieces are separate regions."""
    rotate = rng.random() < 0.4
    grid = not rotate and rng.random() < 0.3
    for _ in range(_TRIES):
        pieces = []
        for _ in range(int(rng.integers(2, 8))):
            w, h = 10 ** rng.uniform(-1.5, -0.2, 2)
            cx, cy = rng.uniform(0, 1, 2)
            if grid:  # corners on a coarse grid: collinear and coincident edges
                cx, cy, w, h = (np.round(v * 8) / 8 for v in (cx, cy, max(w, 0.125),
                                                              max(h, 0.125)))
            r = box(cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
            if rotate:
                r = shapely.affinity.rotate(r, rng.uniform(0, 180), origin="centroid")
            pieces.append(r)
        parts = _parts(shapely.union_all(pieces))
        if parts and rings_apart(parts) and _apart_from_each_other(parts, 1e-3):
            return parts
    return [box(0.0, 0.0, 1.0, 0.5)]


def walk(rng: np.random.Generator) -> list[Polygon]:
    """A random walk buffered to a band (round, mitred or bevelled joins; loops make holes)."""
    for _ in range(_TRIES):
        steps = int(rng.integers(2, 12))
        heading = np.cumsum(rng.normal(0, 1.2, steps))
        length = rng.uniform(0.3, 1.0, steps)
        xy = np.vstack([[0.0, 0.0], np.cumsum(np.column_stack(
            [length * np.cos(heading), length * np.sin(heading)]), axis=0)])
        band = LineString(xy).buffer(
            10 ** rng.uniform(-1.5, -0.5), quad_segs=int(rng.integers(1, 16)),
            cap_style=str(rng.choice(["round", "flat", "square"])),
            join_style=str(rng.choice(["round", "mitre", "bevel"])), mitre_limit=3.0)
        parts = [p for p in _parts(band) if p.area > 0]
        if len(parts) == 1 and rings_apart(parts):
            return parts
    return [LineString([(0, 0), (1, 0)]).buffer(0.2)]


def split(rng: np.random.Generator) -> list[Polygon]:
    """A box cut into conformal regions by 1-4 jagged cuts across it (and maybe one along it),
    sometimes with a hole in one region or a disc region set into one (an inclusion)."""
    width = rng.uniform(1.0, 3.0)
    n_cuts = int(rng.integers(1, 5))
    xs = np.sort(rng.uniform(0.1, 0.9, n_cuts)) * width
    spacing = np.diff(np.concatenate([[0.0], xs, [width]])).min()
    lines = [shapely.boundary(box(0.0, 0.0, width, 1.0))]
    for x in xs:
        k = int(rng.integers(0, 5))
        ys = np.concatenate([[0.0], np.sort(rng.uniform(0.05, 0.95, k)), [1.0]])
        jitter = rng.uniform(-0.4, 0.4, k + 2) * spacing
        jitter[[0, -1]] = rng.uniform(-0.4, 0.4, 2) * spacing
        lines.append(LineString(np.column_stack([x + jitter, ys])))
    if rng.random() < 0.5:
        k = int(rng.integers(0, 4))
        xs_h = np.concatenate([[0.0], np.sort(rng.uniform(0.05, 0.95, k)) * width, [width]])
        lines.append(LineString(np.column_stack([xs_h, rng.uniform(0.3, 0.7, k + 2)])))
    regions = sorted(_parts(shapely.polygonize(shapely.union_all(lines).geoms)),
                     key=lambda p: p.centroid.coords[0])
    pick = int(rng.integers(len(regions)))
    roll = rng.random()
    target = regions[pick]
    pole = shapely.get_coordinates(shapely.maximum_inscribed_circle(target, 1e-3))[0]
    clearance = target.exterior.distance(Point(pole))
    if roll < 0.6 and clearance > 0.04:
        disc = Point(pole).buffer(rng.uniform(0.3, 0.7) * clearance,
                                  quad_segs=int(rng.integers(3, 12)))
        regions[pick] = Polygon(target.exterior, [disc.exterior.coords])
        if roll < 0.3:  # the disc is a region too, sharing its circle with the one around
            regions.append(Polygon(disc.exterior))
    if rings_apart(regions):
        return regions
    return [box(0.0, 0.0, width, 1.0)]


def neck(rng: np.random.Generator) -> list[Polygon]:
    """Two blobs joined by a narrow (possibly bent) channel 0.1 % to 30 % of their size wide."""
    for _ in range(_TRIES):
        d = rng.uniform(1.5, 3.0)
        a = Polygon(_star_ring(rng, int(rng.integers(6, 24)), (0.0, 0.0), 0.6, 1.0))
        b = Polygon(_star_ring(rng, int(rng.integers(6, 24)), (d, 0.0), 0.4, 0.9))
        mid = (0.5 * d, rng.uniform(-0.5, 0.5))
        width = 10 ** rng.uniform(-3, -0.5)
        channel = LineString([(0.0, 0.0), mid, (d, 0.0)]).buffer(
            0.5 * width, cap_style="flat", join_style=str(rng.choice(["round", "mitre"])))
        parts = _parts(shapely.union_all([a, b, channel]))
        if len(parts) == 1 and rings_apart(parts):
            return parts
    return [box(0.0, 0.0, 2.0, 1.0)]


def touching(rng: np.random.Generator) -> list[Polygon]:
    """A box whose holes touch the shell or each other at single points (OGC-valid)."""
    tri = rng.uniform(0.15, 0.35)
    y = rng.uniform(0.3, 0.7)
    notch = Polygon([(1.0, y), (1.0 - tri, y - 0.5 * tri), (1.0 - tri, y + 0.5 * tri)])
    shell = box(0.0, 0.0, 1.0, 1.0)
    holes = [notch]
    if rng.random() < 0.5:  # a second hole touching the first at its tip
        x = 1.0 - tri
        holes.append(Polygon([(x, y + 0.5 * tri), (x - tri, y + tri), (x - tri, y)]))
    return [Polygon(shell.exterior, [h.exterior.coords for h in holes])]


FAMILIES: dict[str, Callable[[np.random.Generator], list[Polygon]]] = {
    "star": star, "rects": rects, "walk": walk, "split": split, "neck": neck}
"""The default families: every domain they make has its rings apart."""
OPTIONAL_FAMILIES: dict[str, Callable[[np.random.Generator], list[Polygon]]] = {
    "touching": touching}


# --------------------------------------------------------------------------- samples


def _messy_ring(rng: np.random.Generator, ring: np.ndarray, insert: bool) -> np.ndarray:
    """The closed ring ``ring`` reversed or not, with repeated points and (``insert``) points
    inserted on its edges (the same polygon: benign mess a mesher must clean up)."""
    a = ring[:-1]
    if rng.random() < 0.5:
        a = a[::-1]
    n = len(a)
    out = []
    for i in range(n):
        out.append(a[i])
        roll = rng.random()
        if roll < 0.1:
            out.append(a[i])
        elif roll < 0.3 and insert:
            t = rng.uniform(0.05, 0.95)
            out.append((1 - t) * a[i] + t * a[(i + 1) % n])
    out = np.array(out)
    return np.vstack([out, out[:1]])


def _messy(rng: np.random.Generator, poly: Polygon, insert: bool) -> Polygon:
    rings = [shapely.get_coordinates(r) for r in (poly.exterior, *poly.interiors)]
    rings = [_messy_ring(rng, r, insert) for r in rings]
    return Polygon(rings[0], rings[1:])


@dataclass(frozen=True)
class Sample:
    """One random domain: its family, seed and index, regions, element size and placement."""

    family: str
    seed: int
    index: int
    regions: tuple[Polygon, ...]
    size: float
    scale: float
    offset: tuple[float, float]

    @property
    def name(self) -> str:
        return f"{self.family}-{self.seed}-{self.index}"

    @property
    def area(self) -> float:
        return float(sum(p.area for p in self.regions))


def sample(rng: np.random.Generator, family: str, *, seed: int = 0, index: int = 0,
           quads: tuple[float, float] = TARGET_QUADS, log_scale: tuple[float, float] = LOG_SCALE,
           max_offset: float = MAX_OFFSET, coarse_share: float = COARSE_SHARE) -> Sample:
    """A domain of ``family`` placed at a random scale and offset, with its element size
    (about ``quads`` quads, or for ``coarse_share`` of the samples 2 to 30)."""
    build = FAMILIES.get(family) or OPTIONAL_FAMILIES[family]
    regions = build(rng)
    if rng.random() < 0.3:  # reversed rings, repeated points, points on edges (not on curves
        # shared by regions: rounded off the edge, they would open cracks between them)
        regions = [_messy(rng, p, insert=len(regions) == 1) for p in regions]
    lo, hi = np.min([p.bounds[:2] for p in regions], axis=0), np.max(
        [p.bounds[2:] for p in regions], axis=0)
    scale = float(10 ** rng.uniform(*log_scale)) / float(max(hi - lo))
    offset = np.zeros(2)
    if rng.random() < 0.5:
        offset = scale * max(hi - lo) * 10 ** rng.uniform(0, math.log10(max_offset), 2)
        offset *= rng.choice([-1.0, 1.0], 2)
    placed = tuple(shapely.transform(p, lambda c: (c - lo) * scale + offset) for p in regions)
    area = sum(p.area for p in placed)
    target = rng.uniform(*quads) if rng.random() >= coarse_share else rng.uniform(2.0, 30.0)
    size = math.sqrt(area / target)
    return Sample(family, seed, index, placed, size, scale, (float(offset[0]), float(offset[1])))


def samples(n: int, seed: int, families: Sequence[str] = tuple(FAMILIES)) -> list[Sample]:
    """``n`` samples, the families in turn; sample i depends only on (seed, i)."""
    return [sample(np.random.default_rng([seed, i]), families[i % len(families)], seed=seed,
                   index=i) for i in range(n)]


def to_geojson(s: Sample) -> dict:
    """The sample as a GeoJSON FeatureCollection (one feature per region), size in properties."""
    features = [{"type": "Feature", "properties": {"region": i},
                 "geometry": shapely.geometry.mapping(p)} for i, p in enumerate(s.regions)]
    return {"type": "FeatureCollection", "features": features,
            "properties": {"name": s.name, "size": s.size}}


def _deviation(domain: BaseGeometry, covered: BaseGeometry, step: float) -> tuple[float, float]:
    a = shapely.segmentize(domain.boundary, step)
    b = shapely.segmentize(covered.boundary, step)
    outside = shapely.distance(domain, shapely.points(shapely.get_coordinates(b))).max()
    return float(shapely.hausdorff_distance(a, b)), float(outside)


def boundary_deviation(regions: Sequence[Polygon], points: np.ndarray, quads: np.ndarray,
                       size: float, region: np.ndarray | None = None) -> tuple[float, float]:
    """(Hausdorff distance between the mesh's and the domain's boundaries, how far the mesh
    reaches outside the domain), both in element sizes, the boundaries densified to size / 20;
    with ``region`` (the region of each quad), the worst of the whole domain and of each
    region's quads against the region (shared curves included)."""
    cells = shapely.polygons(points[quads])
    pairs = [(shapely.union_all(list(regions)), shapely.union_all(cells))]
    if region is not None and len(regions) > 1:
        pairs += [(r, shapely.union_all(cells[region == k])) for k, r in enumerate(regions)]
    worst = np.max([_deviation(d, c, size / 20.0) for d, c in pairs], axis=0)
    return float(worst[0] / size), float(worst[1] / size)


# --------------------------------------------------------------------------- the command


@dataclass(frozen=True)
class FuzzTask:
    """One sample meshed by one policy (the attributes `runner.run_tasks` reads)."""

    sample: Sample
    policy: str
    time_limit: float
    mesher: str = "quadfront"


def _where(exc: BaseException) -> str:
    """``file:line in function`` of the innermost frame of ``exc`` inside quadfront."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if "quadfront" in f.filename]
    if not frames:
        frames = traceback.extract_tb(exc.__traceback__)[-1:]
    if not frames:
        return "?"
    f = frames[-1]
    name = f.filename.split("quadfront/")[-1]
    return f"{name}:{f.lineno} in {f.name}"


def run_fuzz_task(task: FuzzTask) -> dict[str, Any]:
    """Mesh one sample with one policy; a record (status valid / refused / failed)."""
    from quadfront.errors import QuadfrontError
    from quadfront.meshing import mesh

    s = task.sample
    rec: dict[str, Any] = {"status": "failed", "reason": None}
    t0 = time.perf_counter()
    try:
        m = mesh(to_geojson(s), s.size, policy=task.policy, validate=False)
        rec["time_s"] = float(m.info.get("time_s", time.perf_counter() - t0))
        rec["quads"] = int(len(m.quads))
        from quadfront.geometry import cell_areas

        area = float(cell_areas(m.points, m.quads).sum())
        rec["area_err"] = abs(area - s.area) / s.area
        rec["hausdorff_h"], rec["outside_h"] = boundary_deviation(
            s.regions, m.points, m.quads, s.size, np.asarray(m.region))
        reasons = m.validate()
        if rec["area_err"] > AREA_RTOL:
            reasons.append(f"mesh area off the domain's by {rec['area_err']:.2%}")
        if m.info.get("fallbacks", {}).get("whole_mesh_by_rules"):
            rec["remeshed_by_rules"] = True
        if reasons:
            rec["reason"] = "invalid mesh: " + reasons[0][:200]
        else:
            rec["status"] = "valid"
    except QuadfrontError as exc:
        rec["status"] = "refused"
        rec["reason"] = f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"
    except Exception as exc:  # noqa: BLE001 - a traceback is a result here
        rec["reason"] = f"{type(exc).__name__} at {_where(exc)}: {str(exc)[:120]}"
    rec.setdefault("time_s", time.perf_counter() - t0)
    return rec


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n", type=int, default=300, help="random domains (default 300)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--policies", default="rules,sl,rl",
                   help="policies, comma-separated; each domain is meshed by each")
    p.add_argument("--families", default=",".join(FAMILIES),
                   help=f"families in turn (default {','.join(FAMILIES)})")
    p.add_argument("--touching", action="store_true",
                   help="add the family whose holes touch the shell or each other at a point")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--timeout", type=float, default=60.0,
                   help="seconds per mesh before it counts as hung (default 60)")
    p.add_argument("--save-failures", metavar="DIR",
                   help="write every domain not meshed validly here as GeoJSON")
    p.add_argument("--json", metavar="FILE", help="also write every record")
    p.add_argument("--progress", action="store_true",
                   help="a progress bar on stderr even when it is not a terminal")


def _table(rows: list[list[str]]) -> str:
    from quadfront.bench.tables import table

    return table(["family", "runs", "valid", "refused", "failed", "hung", "quads",
                  "us/quad", "hausdorff_h max", "outside_h max"], rows)


def _row(name: str, recs: list[dict[str, Any]]) -> list[str]:
    c = Counter(r["status"] for r in recs)
    quads = sum(r.get("quads", 0) for r in recs if r["status"] == "valid")
    t = sum(r.get("time_s", 0.0) for r in recs if r["status"] == "valid")
    h = [r["hausdorff_h"] for r in recs if "hausdorff_h" in r]
    o = [r["outside_h"] for r in recs if "outside_h" in r]
    return [name, str(len(recs)), str(c["valid"]), str(c["refused"]), str(c["failed"]),
            str(c["hung"]), str(quads), f"{1e6 * t / quads:.1f}" if quads else "-",
            f"{max(h):.3f}" if h else "-", f"{max(o):.3f}" if o else "-"]


def command(args: argparse.Namespace) -> int:
    """``quadfront bench fuzz``: mesh random valid domains; exit 1 on any refusal or failure."""
    from quadfront.bench.runner import _warm_up, run_tasks
    from quadfront.progress import Ticker

    families = [f.strip() for f in args.families.split(",") if f.strip()]
    if args.touching:
        families.append("touching")
    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    unknown = [f for f in families if f not in FAMILIES and f not in OPTIONAL_FAMILIES]
    if unknown or not families or not policies:
        print(f"error: unknown family {', '.join(unknown)} (known: "
              f"{', '.join([*FAMILIES, *OPTIONAL_FAMILIES])})" if unknown else
              "error: no families or no policies", file=sys.stderr)
        return 2
    from quadfront.meshing import POLICIES

    bad = [p for p in policies if p not in POLICIES]
    if bad:
        print(f"error: unknown policy {', '.join(bad)} (available: {', '.join(POLICIES)})",
              file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    cases = samples(args.n, args.seed, families)
    tasks = [FuzzTask(s, p, args.timeout) for s in cases for p in policies]
    print(f"fuzz: {len(cases)} domains (seed {args.seed}; {', '.join(families)}) x "
          f"{len(policies)} policies ({', '.join(policies)}), {args.jobs} jobs, "
          f"{args.timeout:g} s limit per mesh", flush=True)
    for p in policies:  # compile (or load the cache) once here, not in each worker's limit
        _warm_up(p)
    ticker = Ticker(len(tasks), "fuzz", unit="mesh", asked=True if args.progress else None,
                    lines=False)
    records = run_tasks(tasks, jobs=args.jobs, run=run_fuzz_task,
                        progress=lambda i, rec: ticker(f"{tasks[i].sample.name} "
                                                       f"({tasks[i].policy})"))
    ticker.close()
    for task, rec in zip(tasks, records):
        if "status" not in rec:  # a timeout or a dead worker (run_tasks' own records)
            err = rec.get("error") or "no record"
            rec["status"] = "hung" if "timed out" in err else "failed"
            rec["reason"] = err
        rec.update(name=task.sample.name, family=task.sample.family, policy=task.policy,
                   size=task.sample.size, scale=task.sample.scale)
    rows = [_row(f"{f} ({p})", [r for r in records if r["family"] == f and r["policy"] == p])
            for f in families for p in policies]
    rows.append(_row("all", records))
    print(_table(rows))
    bad_recs = [r for r in records if r["status"] != "valid"]
    reasons = Counter(f"{r['status']}: {r['reason']}" for r in bad_recs)
    if reasons:
        print("\nnot valid (count: reason):")
        for text, count in reasons.most_common():
            print(f"  {count:4d}: {text}")
        print("domains: " + ", ".join(sorted({f"{r['name']} ({r['policy']})"
                                              for r in bad_recs})[:20]))
    remeshed = sum(1 for r in records if r.get("remeshed_by_rules"))
    if remeshed:
        print(f"learned meshes refused by the guard and re-meshed by rules: {remeshed}")
    if args.save_failures and bad_recs:
        out = Path(args.save_failures)
        out.mkdir(parents=True, exist_ok=True)
        for s in cases:
            if any(r["name"] == s.name for r in bad_recs):
                Path(out, f"{s.name}.geojson").write_text(json.dumps(to_geojson(s)) + "\n",
                                                          encoding="utf-8")
        print(f"wrote the failing domains to {out}/")
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1) + "\n", encoding="utf-8")
    print(f"wall time {time.perf_counter() - t0:.1f} s")
    return 1 if bad_recs else 0
