"""Embedded constraints on seeded random cases and the ``quadfront bench embed`` command.

    quadfront bench embed [--n 40] [--seed 7] [--policy rules] [--only NAMES]

Each case (`cases`) is a domain (a square, a plate with a hole, an L, an annulus, the two
conformal regions of ``two_regions``, a gear), placed at a scale of 1e-3, 1 or 1e5 with an
offset, an element size of a twelfth to a thirtieth of its span, and a few constraints drawn
with a `numpy.random.Generator` seeded from ``(seed, index)``: cracks with two free tips,
cracks from the boundary with one, closed interfaces (circles and polygons), polylines, points.
The command meshes each case with and without its constraints, checks both with the
validator (against the domain; the constrained one also for conformity: every constraint
segment a chain of mesh edges, every point a vertex) and prints one row per case and the
means (mean scaled Jacobian, worst, EP share) side by side.
"""
from __future__ import annotations

import argparse
import math
import time
import zlib
from dataclasses import dataclass

import numpy as np
import shapely

__all__ = ["EmbedCase", "add_arguments", "cases", "command"]

_DOMAINS = ("square", "plate_hole", "l_shape", "annulus", "two_regions", "gear")
_SCALES = ((1e-3, (0.0, 0.0)), (1.0, (0.0, 0.0)), (1e5, (3e5, -2e5)))


@dataclass(frozen=True)
class EmbedCase:
    name: str
    domain: object          # a quadfront Domain
    size: float
    embed: tuple            # quadfront.embed.Constraint, ...


def _base(kind: str):
    from quadfront import examples, load, shapes

    if kind == "square":
        return load([(0, 0), (1, 0), (1, 1), (0, 1)])
    if kind == "plate_hole":
        return load([[(0, 0), (2, 0), (2, 1), (0, 1)], shapes.circle((1.0, 0.5), 0.2, 48)])
    if kind == "l_shape":
        return load(examples.path("l_shape"))
    if kind == "annulus":
        return load([shapes.circle((0, 0), 1.0, 96), shapes.circle((0, 0), 0.4, 48)])
    if kind == "two_regions":
        return load(examples.path("two_regions"))
    return load(examples.path("gear"))


def _moved(dom, scale: float, off):
    from quadfront.domain import Domain, Region

    off = np.asarray(off, float)
    return Domain(tuple(Region(r.exterior * scale + off, tuple(h * scale + off for h in r.holes))
                        for r in dom.regions))


def _clear(geom, region_polys, others, gap: float) -> bool:
    inside = any(shapely.covers(shapely.buffer(p, -gap), geom) for p in region_polys)
    return inside and all(shapely.distance(geom, o) > gap for o in others)


def _draw(rng: np.random.Generator, dom, size: float, n: int) -> list:
    """Up to ``n`` constraints clear of each other and (free tips) of the boundary."""
    polys = [shapely.Polygon(r.exterior, list(r.holes)) for r in dom.regions]
    union = shapely.union_all(polys)
    lo, hi = np.array(dom.bounds[:2]), np.array(dom.bounds[2:])
    span = float((hi - lo).max())
    out: list = []
    for _ in range(400):
        if len(out) >= n:
            break
        kind = rng.choice(["crack", "edge_crack", "interface", "polyline", "point"],
                          p=[0.3, 0.2, 0.2, 0.15, 0.15])
        p = lo + rng.uniform(0, 1, 2) * (hi - lo)
        a = rng.uniform(0, 2 * math.pi)
        u = np.array([math.cos(a), math.sin(a)])
        length = rng.uniform(0.12, 0.35) * span
        if kind == "crack":
            xy = np.array([p, p + length * u])
        elif kind == "polyline":
            turns = np.cumsum(rng.uniform(-0.8, 0.8, 3)) + a
            steps = np.column_stack([np.cos(turns), np.sin(turns)]) * length / 3
            xy = np.vstack([p, p + np.cumsum(steps, axis=0)])
        elif kind == "interface":
            r = rng.uniform(2.0 * size, 0.2 * span)
            m = int(rng.integers(4, 9)) if rng.uniform() < 0.3 else max(12, int(2 * math.pi * r
                                                                                / size))
            t = np.linspace(0, 2 * math.pi, m + 1)[:-1] + rng.uniform(0, 1)
            xy = np.column_stack([p[0] + r * np.cos(t), p[1] + r * np.sin(t)])
            xy = np.vstack([xy, xy[:1]])
        elif kind == "point":
            xy = p[None]
        else:   # from the nearest boundary point inwards
            b = shapely.get_coordinates(shapely.shortest_line(union.boundary,
                                                              shapely.points(p)))
            d = b[1] - b[0]
            if np.hypot(*d) == 0:
                continue
            d = d / np.hypot(*d)
            xy = np.array([b[0], b[0] + length * d])
            geom = shapely.linestrings(xy)
            inner = shapely.linestrings([xy[0] + 0.5 * size * d, xy[1]])
            if _clear(inner, polys, [c for _, c in out], size) and shapely.covers(union, geom):
                out.append((xy, geom))
            continue
        geom = shapely.points(xy[0]) if kind == "point" else shapely.linestrings(xy)
        if _clear(geom, polys, [c for _, c in out], size):
            out.append((xy, geom))
    return [xy for xy, _ in out]


def cases(n: int = 40, seed: int = 7) -> list[EmbedCase]:
    """``n`` seeded cases (module doc); case i depends only on (seed, i)."""
    from quadfront.embed import parse

    out = []
    for i in range(n):
        rng = np.random.default_rng([seed, zlib.crc32(f"embed-{i}".encode())])
        kind = _DOMAINS[i % len(_DOMAINS)]
        scale, off = _SCALES[(i // len(_DOMAINS)) % len(_SCALES)]
        dom = _moved(_base(kind), scale, off)
        lo, hi = np.array(dom.bounds[:2]), np.array(dom.bounds[2:])
        size = float((hi - lo).max()) / rng.uniform(12, 30)
        drawn = _draw(rng, dom, size, int(rng.integers(1, 5)))
        out.append(EmbedCase(f"{kind}-{i}", dom, size, tuple(parse([np.asarray(x)
                                                                       for x in drawn]))))
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n", type=int, default=40, help="cases (default 40)")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--policy", default="rules")
    p.add_argument("--only", metavar="NAMES", help="only these cases (comma-separated)")


def _row(m) -> tuple:
    q = m.quality()
    return q["sj_mean"], q["sj_worst"], q["ep_frac"]


def command(args: argparse.Namespace) -> int:
    from quadfront import mesh

    only = set(args.only.split(",")) if args.only else None
    rows, bad, run = [], [], 0
    print(f"{'case':16s} {'cons':>4s} {'quads':>6s} {'sj_mean':>7s} {'sj_worst':>8s} "
          f"{'ep%':>5s} | {'plain sj_mean':>13s} {'sj_worst':>8s} {'ep%':>5s}  time_s  status")
    for c in cases(args.n, args.seed):
        if only and c.name not in only:
            continue
        run += 1
        t0 = time.perf_counter()
        try:
            m = mesh(c.domain, c.size, policy=args.policy, embed=list(c.embed))
            status = "ok" if not m.validate() else "INVALID"
        except Exception as exc:  # noqa: BLE001 (a failure is a row, not the end of the run)
            print(f"{c.name:16s} ERROR {type(exc).__name__}: {str(exc)[:80]}")
            bad.append(c.name)
            continue
        dt = time.perf_counter() - t0
        plain = mesh(c.domain, c.size, policy=args.policy)
        a, b = _row(m), _row(plain)
        rows.append((a, b))
        if status != "ok":
            bad.append(c.name)
        print(f"{c.name:16s} {len(c.embed):4d} {len(m.quads):6d} {a[0]:7.3f} {a[1]:8.3f} "
              f"{100 * a[2]:5.1f} | {b[0]:13.3f} {b[1]:8.3f} {100 * b[2]:5.1f}  {dt:6.2f}  "
              f"{status}")
    if rows:
        arr = np.array(rows)
        ea, pa = arr[:, 0].mean(axis=0), arr[:, 1].mean(axis=0)
        print(f"mean over cases: with constraints sj_mean {ea[0]:.3f}, sj_worst {ea[1]:.3f}, "
              f"EP {100 * ea[2]:.1f}%; without: sj_mean {pa[0]:.3f}, sj_worst {pa[1]:.3f}, "
              f"EP {100 * pa[2]:.1f}%")
    print(f"valid and conforming: {run - len(bad)}/{run}")
    if bad:
        print(f"not valid: {', '.join(bad)}")
    return 1 if bad else 0
