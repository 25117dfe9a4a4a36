"""The paper's five domains, rebuilt from open data for ``quadfront bench paper``.

The paper (Table 2, Figs. 1a and 8-11) meshes five domains: a random curve, the CMU logo in a
box, a knee-joint cross-section of four regions, a three-element airfoil in a box and the map
of Lake Superior. Its inputs are not published and this package downloads nothing, so each is
rebuilt here in code, deterministically (fixed seeds), with the same challenges:

========  ==================================================================================
curve     a random polygon made the paper's way (`random_curve`)
cmu_logo  a rectangle minus the outline of the text "CMU" (exterior domain; `cmu_logo`)
knee      femur, femoral cartilage, tibial cartilage, tibia: four regions sharing curves
          (`knee_joint`)
airfoil   slat, main element and flap in a box (`airfoil`, from `suites`)
lake      a fractal lake outline, unevenly digitised, with 14 islands of very different
          sizes (`lake`)
========  ==================================================================================

`PAPER_DOMAINS` lists them with their element sizes; `paper_cases` gives them as benchmark
cases. `quadfront.bench.paper_run` meshes them with every policy and Gmsh,
`quadfront.bench.paper_report` prints Table 2 and draws the figures.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Point, Polygon, box
from shapely.geometry.base import BaseGeometry
from shapely.ops import polygonize

from quadfront.bench.suites import Case, glyphs, three_element_airfoil
from quadfront.domain import Domain, load, min_corner_angle
from quadfront.shapes import paper_polygon

__all__ = [
    "KNEE_REGIONS",
    "PAPER_DOMAINS",
    "PaperDomain",
    "airfoil",
    "cmu_logo",
    "knee_joint",
    "lake",
    "paper_cases",
    "random_curve",
]

PAPER_SEED = 2023
"""First word of every generator seed here (the paper's year), so the domains are fixed."""

# --------------------------------------------------------------------------- the five domains

CURVE_N = 16
CURVE_SEED = 736
"""`random_curve`'s polygon: 16 points, seed 736 (see its docstring for how it was chosen)."""


def random_curve(seed: int = CURVE_SEED, n: int = CURVE_N) -> Domain:
    """The paper's "curve" (Fig. 1a): ``n`` random points in the unit square joined in order.

    Made exactly as the paper makes its training boundaries, by
    `quadfront.shapes.paper_polygon` (a point whose segment would cross an earlier one is
    re-drawn), from the generator ``default_rng([PAPER_SEED, n, seed])``; not smoothed.
    Random polygons are often degenerate (sub-degree slivers, necks thinner than an element),
    so the seed was picked, not smoothed away: of seeds 0..1499 for ``n = 16``, 13 give a
    polygon whose sharpest corner is at least 20 degrees, whose area is at least 0.25 and
    that stays one piece when shrunk by 0.015 (no neck narrower than 0.03); seed 736 has the
    largest sharpest corner of those (43 degrees). `curve_is_reasonable` checks this.
    """
    return load(paper_polygon(np.random.default_rng([PAPER_SEED, n, seed]), n))


def curve_is_reasonable(domain: Domain, min_angle: float = 20.0, neck: float = 0.015,
                        min_area: float = 0.25) -> bool:
    """The acceptance test `random_curve`'s seed was chosen by (one region, no holes)."""
    poly = domain.to_shapely()
    shrunk = poly.buffer(-neck)
    return (len(domain.regions) == 1 and not domain.regions[0].holes
            and min_corner_angle(domain) >= min_angle and poly.area >= min_area
            and shrunk.geom_type == "Polygon" and not shrunk.is_empty)


def cmu_logo(text: str = "CMU", margin: float = 0.2, resolution: float = 0.01) -> Domain:
    """The paper's Fig. 8: a rectangle minus the outline of ``text`` (an exterior domain).

    The letters are DejaVu Sans (shipped with matplotlib; `suites.glyphs`, font size 1, so
    "CMU" is 2.15 x 0.76), their Bezier outlines flattened to chords of about
    ``resolution``; the box leaves ``margin`` around them. Sharp corners (the M's notches,
    the C's cut ends) and narrow gaps between letters are the challenge. Letter counters
    (an O's inside) would become separate regions.
    """
    letters = glyphs(text, resolution=resolution).to_shapely()
    x0, y0, x1, y1 = letters.bounds
    frame = box(x0 - margin, y0 - margin, x1 + margin, y1 + margin)
    return load(frame.difference(letters))


KNEE_REGIONS = ("femur", "femoral cartilage", "tibial cartilage", "tibia")
"""Region names of `knee_joint`, in region order."""

_ARC_SEGMENTS = 16  # shapely buffer segments per quarter circle
_KNEE_GRID = 1e-6  # snap-rounding grid of the knee's linework (the knee is ~2 x 3)
_KNEE_SIMPLIFY = 2e-4  # drops the near-duplicate vertices shapely's buffers leave


def _rounded(geom: BaseGeometry, radius: float) -> BaseGeometry:
    """``geom`` with concave and convex corners rounded to ``radius`` (closing, then opening)."""
    q = _ARC_SEGMENTS
    return geom.buffer(radius, quad_segs=q).buffer(-2 * radius, quad_segs=q).buffer(
        radius, quad_segs=q)


def knee_joint(cartilage: tuple[float, float] = (0.065, 0.06)) -> Domain:
    """The paper's Fig. 9: a knee-joint cross-section of four regions sharing curves exactly.

    Regions, in order (`KNEE_REGIONS`): femur (shaft and two condyles), femoral cartilage (a
    layer ``cartilage[0]`` thick round the condyles and the intercondylar notch), tibial
    cartilage (a layer ``cartilage[1]`` thick on the plateau, pressed into the femoral one:
    the two cartilages share their contact curves) and tibia (plateau with two shallow bowls,
    shaft). Shared curves: femur / femoral cartilage, femoral / tibial cartilage (two contact
    arcs), tibial cartilage / tibia. Bones are about 1.8 wide and 1.45 tall each.

    Built with shapely: buffered, rounded unions of discs and boxes (simplified to drop the
    near-duplicate vertices buffers leave), cartilage as a buffer ring minus its bone, cut
    square to the bone surface. Then the boundaries of the four pieces are noded together
    with snap rounding (``grid_size`` 1e-6) and polygonised, so each region is one face of
    one noded linework and adjacent regions carry identical polylines on every shared curve.
    """
    t_femoral, t_tibial = cartilage
    q = _ARC_SEGMENTS
    condyles = [Point(-0.46, 0.40).buffer(0.38, quad_segs=q),
                Point(0.46, 0.38).buffer(0.36, quad_segs=q)]
    femur = shapely.union_all([
        *condyles,
        Polygon([(-0.84, 0.40), (0.82, 0.38), (0.36, 1.05), (-0.36, 1.05)]),
        box(-0.36, 0.6, 0.36, 1.8),
    ])
    femur = shapely.simplify(_rounded(femur, 0.12).intersection(box(-2, -2, 2, 1.5)),
                             _KNEE_SIMPLIFY)
    tibia = shapely.union_all([
        box(-0.92, -0.50, 0.92, -0.05),
        Polygon([(-0.92, -0.3), (0.92, -0.3), (0.42, -0.85), (-0.42, -0.85)]),
        box(-0.42, -1.6, 0.42, -0.6),
    ])
    bowls = [Point(-0.46, 0.71).buffer(0.80, quad_segs=2 * q),
             Point(0.46, 1.11).buffer(1.20, quad_segs=2 * q)]
    tibia = shapely.simplify(
        _rounded(tibia.difference(shapely.union_all(bowls)), 0.05).intersection(
            box(-2, -1.45, 2, 2)), _KNEE_SIMPLIFY)
    femoral = shapely.simplify(femur.buffer(t_femoral, quad_segs=q), _KNEE_SIMPLIFY)
    femoral = femoral.difference(femur).intersection(box(-2, -2, 2, 0.39))
    tibial = shapely.simplify(tibia.buffer(t_tibial, quad_segs=q), _KNEE_SIMPLIFY)
    tibial = tibial.difference(tibia).intersection(box(-0.8, -0.3, 0.8, 2)).difference(femoral)
    pieces = [femur, femoral, tibial, tibia]
    lines = shapely.union_all([p.boundary for p in pieces], grid_size=_KNEE_GRID)
    faces = list(polygonize(lines))
    regions = []
    for name, piece in zip(KNEE_REGIONS, pieces):
        mine = [f for f in faces if piece.contains(f.representative_point())]
        if len(mine) != 1 or abs(mine[0].area - piece.area) > 1e-4 * piece.area:
            raise RuntimeError(f"knee_joint: the {name} is not one face of the linework")
        regions.append(mine[0])
    return load(regions_as_rings(regions))


def regions_as_rings(polys: Sequence[Polygon]) -> list[list[np.ndarray]]:
    """Shapely polygons as `load`'s coordinate lists: one region each, exterior then holes."""
    return [[np.asarray(p.exterior.coords)[:-1], *(np.asarray(h.coords)[:-1] for h in p.interiors)]
            for p in polys]


def airfoil() -> Domain:
    """The paper's Fig. 10: slat, main element and deflected flap cut out of a box.

    `suites.three_element_airfoil` (NACA 4412 slat and flap, 2412 main element, sharp
    trailing edges; box 2.6 x 1.6). The paper also adds two boundary layers on the airfoil;
    the benchmark measures them separately (`PaperDomain.layers`).
    """
    return three_element_airfoil()


LAKE_SEED = 5


def _radial_noise(rng: np.random.Generator, t: np.ndarray, modes: int, roughness: float,
                  amplitude: float) -> np.ndarray:
    """exp of a random Fourier series in ``t``, mode k of amplitude ~ ``k ** -roughness``."""
    k = np.arange(1, modes + 1)
    amp = amplitude * k ** (-roughness) * rng.standard_normal(modes)
    phase = rng.uniform(0.0, 2.0 * np.pi, modes)
    return np.exp((amp[:, None] * np.cos(k[:, None] * t[None, :] + phase[:, None])).sum(axis=0))


def lake(seed: int = LAKE_SEED, vertices: int = 500, islands: int = 14,
         radii: tuple[float, float] = (0.02, 0.3), roughness: float = 1.5,
         amplitude: float = 0.32) -> Domain:
    """The paper's Fig. 11 (Lake Superior): a fractal lake with islands of very different sizes.

    The shore is an ellipse 4.4 x 1.8 scaled radially by fractal noise (150 modes, amplitude
    ~ ``k ** -roughness``), digitised with ``vertices`` points whose spacing varies ninefold
    along the shore (the unbalanced seeds of a traced map: dense and sparse stretches). The
    ``islands`` islands are noisy blobs of radius log-uniform in ``radii`` (areas differ by
    more than 100x); the largest is stretched and turned, like Isle Royale. Islands stay 0.1
    inside the shore and 0.07 apart. Generator ``default_rng([PAPER_SEED, seed])``.
    """
    rng = np.random.default_rng([PAPER_SEED, seed])
    density = np.exp(1.1 * np.sin(4.0 * np.pi * np.arange(vertices) / vertices
                                  + rng.uniform(0.0, 2.0 * np.pi)))
    t = 2.0 * np.pi * np.concatenate([[0.0], np.cumsum(density)[:-1]]) / density.sum()
    r = _radial_noise(rng, t, 150, roughness, amplitude)
    shore = np.column_stack([2.2 * r * np.cos(t), 0.9 * r * np.sin(t)])
    water = Polygon(shore)
    inner = water.buffer(-0.1)
    x0, y0, x1, y1 = inner.bounds
    sizes = np.sort(np.exp(rng.uniform(math.log(radii[0]), math.log(radii[1]), islands)))[::-1]
    isles: list[Polygon] = []
    for k, radius in enumerate(sizes):
        for _ in range(5000):
            m = max(20, int(250 * radius))
            s = 2.0 * np.pi * np.arange(m) / m
            rr = radius * _radial_noise(rng, s, min(16, m // 3), roughness + 0.1, 0.3)
            ring = np.column_stack([rr * np.cos(s), rr * np.sin(s)])
            if k == 0:  # the big one: long and turned
                c, sn = math.cos(0.44), math.sin(0.44)
                ring = np.column_stack([2.5 * ring[:, 0], ring[:, 1]]) @ np.array([[c, sn],
                                                                                  [-sn, c]])
            isle = Polygon(ring + rng.uniform((x0, y0), (x1, y1)))
            if isle.is_valid and inner.contains(isle) and all(
                    isle.distance(other) >= 0.07 for other in isles):
                isles.append(isle)
                break
    return load([shore, *(np.asarray(i.exterior.coords)[:-1] for i in isles)])


@dataclass(frozen=True)
class PaperDomain:
    """One of the paper's domains: how to build it and the benchmark's settings for it."""

    name: str
    title: str
    """As in the paper's Table 2."""
    build: Callable[[], Domain]
    size: float
    """Default element size (domain units): a few thousand quads at most."""
    layers: int = 0
    """Boundary layers on the holes also measured for quadfront (the paper's airfoil: 2)."""
    color: str | None = None
    """Face colouring of the figure (``"region"`` for the knee's four regions)."""

    def case(self, size_factor: float = 1.0) -> Case:
        return Case(self.name, self.build(), self.size * size_factor, ("paper",))


PAPER_DOMAINS: tuple[PaperDomain, ...] = (
    PaperDomain("curve", "Curve", random_curve, 0.019),
    PaperDomain("cmu_logo", "CMU Logo", cmu_logo, 0.05),
    PaperDomain("knee", "Knee Joint", knee_joint, 0.045, color="region"),
    PaperDomain("airfoil", "Air Foil", airfoil, 0.04, layers=2),
    PaperDomain("lake", "Lake Superior", lake, 0.08),
)
"""The five domains, in the paper's order. The sizes give about 1.3k-3.6k quads with the
rules policy (the paper's meshes have 1.1k-11.6k elements)."""


def paper_domain(name: str) -> PaperDomain:
    for spec in PAPER_DOMAINS:
        if spec.name == name:
            return spec
    raise ValueError(f"no paper domain named {name!r} "
                     f"(choose from {', '.join(s.name for s in PAPER_DOMAINS)})")


def paper_cases(size_factor: float = 1.0, names: Sequence[str] | None = None) -> list[Case]:
    """The paper's domains as benchmark cases (sizes times ``size_factor``), in paper order."""
    specs = PAPER_DOMAINS if names is None else [paper_domain(n) for n in names]
    return [spec.case(size_factor) for spec in specs]
