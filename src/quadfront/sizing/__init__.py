"""Element sizes: the size fields ``quadfront.mesh(size=...)`` and ``--size-field`` accept,
graded, and the resolved ``Sizing`` of one mesh that seeding and the advancing front follow.

A *size field* is h(x, y) in domain units, vectorised: ``field(x, y)`` takes two float arrays
of one shape and returns the sizes there. ``field(spec)`` makes one from:

- a number: the same size everywhere;
- a Python callable ``h(x, y)`` (numpy arrays in, an array of their shape or a number out,
  positive and finite over the domain's bounding box; a callable that fails on arrays is
  called point by point);
- ``Distance``: Gmsh's Distance + Threshold fields. d is the distance to given points and
  polylines; h = h_min where d <= dist_min, h_max where d >= dist_max, linear between;
- ``Grid``: a background grid, bilinear between its nodes, the nearest node's value outside
  it (a ``.npz`` file with arrays ``x`` (nx,) and ``y`` (ny,), both increasing, and ``h``
  (ny, nx): ``h[j, i]`` is the size at ``(x[i], y[j])``, as ``np.meshgrid(x, y)`` lays it);
- a JSON file (``.json``) of the CLI's format, a ``.npz`` grid file;
- a list of any of these: their minimum.

The JSON format of ``--size-field FILE.json``: a number, an object, or a list of them (their
minimum). Objects: ``{"type": "distance", "points": [[x, y], ...], "curves": [[[x, y], ...],
...], "h_min": .., "h_max": .., "dist_min": .., "dist_max": ..}`` (points or curves may be
left out, not both) and ``{"type": "grid", "file": "bg.npz"}`` (a path relative to the JSON
file).

A per-region size (a ``size`` property on a GeoJSON polygon feature, ``Region.size``) caps the
size inside that region, its boundary included.

Gradation. ``resolve`` grades the field so that neighbouring elements differ by at most the
factor ``gradation`` G (default 1.5): |grad h| <= 2 (G - 1) / (G + 1), the slope at which two
elements whose centres are (h1 + h2) / 2 apart differ by exactly G. A field that is not
uniform is sampled on a background grid over the domain's bounding box (cells of about half
its smallest size, at most ``GRID_CELLS`` a side) and graded there by chamfer sweeps
(``spread_sizes``, the kernel the front's own size field uses); the seeds and the advancing
front read it bilinearly. The element count a field gives is estimated as the integral of
1 / h^2 over the domain (``Sizing.count``).
"""
from __future__ import annotations

from .fields import Constant, Distance, Field, Function, Grid, Min, field, read_json
from .graded import (DEFAULT_ELEMENTS_PER_TURN, DEFAULT_GRADATION, MIN_SIZE_DIVISOR, Sizing,
                     check_count, check_size, feature_size, resolve, slope, spread_sizes, split_flat_edges, subdivide)

__all__ = ["DEFAULT_ELEMENTS_PER_TURN", "DEFAULT_GRADATION", "MIN_SIZE_DIVISOR", "Constant",
           "Distance", "Field", "Function", "Grid", "Min", "Sizing", "check_count", "check_size",
           "feature_size", "field", "read_json", "resolve", "slope", "spread_sizes",
           "split_flat_edges", "subdivide"]
