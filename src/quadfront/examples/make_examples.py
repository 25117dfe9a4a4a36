"""Regenerate the example domains shipped in this folder (deterministic; no randomness).

    python -m quadfront.examples.make_examples [OUT_DIR]

Each domain is built from formulas, cleaned and validated by `quadfront.domain.load`, and
written as a GeoJSON FeatureCollection (one feature per region) with coordinates rounded
to 12 decimals (the examples are about unit size) so the files are identical on every platform.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from quadfront import shapes
from quadfront.domain import Domain, load


def square_hole() -> Domain:
    """The unit square with a circular hole of radius 0.25 at its center (64 segments)."""
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    return load([square, shapes.circle((0.5, 0.5), 0.25, 64)])


def l_shape() -> Domain:
    """The L-shaped domain [0, 2]^2 minus [1, 2]^2 (one re-entrant corner)."""
    return load([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)])


#: The example gear's tooth (see `quadfront.shapes.GEAR_TOOTH`): root arc, rising flank, tip arc,
#: falling flank, with a vertex in the middle of each arc.
GEAR_TOOTH = ((0.0, False), (0.125, False), (0.25, False), (0.4, True), (0.5, True), (0.6, True),
              (0.75, False), (0.875, False))


def gear() -> Domain:
    """A spur-gear-like polygon: 20 trapezoidal teeth and a circular central hole."""
    return shapes.gear(teeth=20, tip=1.0, root=0.82, bore=0.3, tooth=GEAR_TOOTH)


def two_regions() -> Domain:
    """The rectangle [0, 2] x [0, 1] split by the curve y = 0.5 + 0.15 sin(pi x) into two regions.

    Both regions carry the same 41 vertices along the shared curve.
    """
    x = np.linspace(0.0, 2.0, 41)
    curve = np.column_stack([x, 0.5 + 0.15 * np.sin(np.pi * x)])
    curve = np.round(curve, 12)
    lower = np.vstack([[(0.0, 0.0), (2.0, 0.0)], curve[::-1]])
    upper = np.vstack([curve, [(2.0, 1.0), (0.0, 1.0)]])
    return load([[lower], [upper]])


def text(word: str = "quad", resolution: float = 0.015) -> Domain:
    """The outline of `word` in DejaVu Sans (shipped with matplotlib), one region per glyph.

    Glyph counters (the bowls of q, a, d) are holes. Bezier curves are flattened into
    chords of about `resolution` (the font size is 1, so the word is about 2.4 wide).
    """
    import matplotlib
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath

    font = FontProperties(fname=str(Path(matplotlib.get_data_path()) / "fonts/ttf/DejaVuSans.ttf"))
    path = TextPath((0.0, 0.0), word, size=1.0, prop=font)
    rings: list[np.ndarray] = []
    current: list[np.ndarray] = []
    for segment, code in path.iter_bezier():
        if code == path.MOVETO:
            if len(current) > 2:
                rings.append(np.array(current))
            current = [segment.control_points[0]]
            continue
        ctrl = segment.control_points
        if segment.degree == 1:
            current.append(ctrl[-1])
            continue
        length = float(np.hypot(*np.diff(ctrl, axis=0).T).sum())
        n = int(np.clip(np.ceil(length / resolution), 2, 32))
        current.extend(segment(np.linspace(0.0, 1.0, n + 1)[1:]))
    if len(current) > 2:
        rings.append(np.array(current))

    from shapely import Point, Polygon

    rings = [r for r in rings if Polygon(r).area > 1e-9]  # fonts hold empty contours too
    polys = [Polygon(r) for r in rings]
    depth = [
        sum(q.contains(Point(r[0])) for q in polys if q is not p) for r, p in zip(rings, polys)
    ]
    outers = [i for i, d in enumerate(depth) if d % 2 == 0]
    regions = {i: [rings[i]] for i in outers}
    for i, d in enumerate(depth):
        if d % 2 == 1:
            owner = min(
                (o for o in outers if polys[o].contains(Point(rings[i][0]))),
                key=lambda o: polys[o].area,
            )
            regions[owner].append(rings[i])
    ordered = sorted(outers, key=lambda o: polys[o].bounds[0])
    return load([regions[o] for o in ordered])


def airfoil_box(n: int = 60, thickness: float = 0.12) -> Domain:
    """The box [-1, 2] x [-1, 1] minus a NACA 00xx airfoil of chord 1 (closed trailing edge)."""
    beta = np.linspace(0.0, np.pi, n + 1)
    x = 0.5 * (1.0 - np.cos(beta))  # cosine spacing: fine at both edges
    yt = (
        5.0
        * thickness
        * (0.2969 * np.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1036 * x**4)
    )
    upper = np.column_stack([x[::-1], yt[::-1]])  # trailing edge -> leading edge
    lower = np.column_stack([x[1:-1], -yt[1:-1]])  # leading edge -> trailing edge, ends excluded
    airfoil = np.vstack([upper, lower])
    box = [(-1.0, -1.0), (2.0, -1.0), (2.0, 1.0), (-1.0, 1.0)]
    return load([box, airfoil])


def plate_crack() -> Domain:
    """The plate [0, 2] x [0, 1] with a hole of radius 0.15 at (1.3, 0.5) (48 segments), an
    edge crack from (0, 0.5) to a free tip at (0.5, 0.5), a kinked crack with two free tips
    and a gauge point: embedded constraints (``quadfront.embed``), one feature each."""
    plate = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)]
    feats = [{"type": "Feature", "properties": {"name": name}, "geometry": geom} for name, geom in (
        ("crack", {"type": "LineString", "coordinates": [[0.0, 0.5], [0.5, 0.5]]}),
        ("kinked", {"type": "LineString",
                    "coordinates": [[1.55, 0.15], [1.7, 0.3], [1.72, 0.45]]}),
        ("gauge", {"type": "Point", "coordinates": [1.7, 0.8]}))]
    domain = shapes_domain(plate, shapes.circle((1.3, 0.5), 0.15, 48))
    return load({"type": "FeatureCollection", "features": domain["features"] + feats})


def shapes_domain(*rings) -> dict:
    return load(list(rings)).to_geojson()


EXAMPLES: dict[str, Callable[[], Domain]] = {
    "square_hole": square_hole,
    "l_shape": l_shape,
    "gear": gear,
    "two_regions": two_regions,
    "text": text,
    "airfoil_box": airfoil_box,
    "plate_crack": plate_crack,
}


def _rounded(obj: object) -> object:
    if isinstance(obj, float):
        return round(obj, 12) + 0.0  # + 0.0: no negative zeros
    if isinstance(obj, list):
        return [_rounded(v) for v in obj]
    if isinstance(obj, dict):
        return {k: _rounded(v) for k, v in obj.items()}
    return obj


def write(domain: Domain, path: Path, name: str) -> None:
    """Write `domain` as GeoJSON, one feature per line."""
    data = _rounded(domain.to_geojson())
    features = ",\n".join(json.dumps(f, separators=(",", ":")) for f in data["features"])
    path.write_text(
        f'{{"type":"FeatureCollection","name":{json.dumps(name)},"features":[\n{features}\n]}}\n',
        encoding="utf-8",
    )


def main(argv: list[str] | None = None) -> int:
    """Write every example to OUT_DIR (default: this package folder)."""
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path(__file__).parent
    out.mkdir(parents=True, exist_ok=True)
    for name, make in EXAMPLES.items():
        target = out / f"{name}.geojson"
        write(make(), target, name)
        check = load(target)
        print(
            f"{target}: {len(check.regions)} region(s), {check.n_vertices} vertices, "
            f"area {check.area:.6g}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
