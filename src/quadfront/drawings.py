"""CAD drawings (DXF) and vector art (SVG) read into labelled raw rings for `quadfront.domain`.

`read(path)` picks the reader by extension (``.dxf`` through ezdxf, ``.svg`` through
svgelements: the optional extra ``quadfront[cad]``) and returns a `Drawing`: the regions'
rings as `quadfront._sources` returns them, plus the drawing's units.

Curves are flattened into chords whose deviation from the drawn curve stays below the
flattening tolerance: ``FLATTEN_RTOL`` times the diagonal of the drawing's bounding box unless
the caller passes ``tolerance`` (in drawing units):
``quadfront.mesh(quadfront.drawings.read("part.dxf", tolerance=0.01), size=0.5)`` (a
`Drawing` is a domain source like a path). Circular arcs are sampled on one grid of
angles per circle (``2 pi k / N``, ``N`` from the radius and the tolerance), so two drawings
of the same arc, or of pieces of it, give bitwise identical vertices and shared curves stay
conformal. How loops become regions and holes is described in `quadfront.drawings_dxf` and
`quadfront.drawings_svg`; what both share is in `quadfront.drawings_common`.
"""
from __future__ import annotations

import math
from pathlib import Path

from quadfront.drawings_common import (
    EXTENSIONS,
    FLATTEN_RTOL,
    JOIN_RTOL,
    Drawing,
    DrawingWarning,
)
from quadfront.errors import DomainError

__all__ = ["EXTENSIONS", "FLATTEN_RTOL", "JOIN_RTOL", "Drawing", "DrawingWarning", "read"]


def read(path: Path, tolerance: float | None = None) -> Drawing:
    """The regions of the DXF or SVG drawing at ``path`` (by extension); see the module doc."""
    ext = Path(path).suffix.lower()
    if tolerance is not None and not (math.isfinite(tolerance) and tolerance > 0):
        raise DomainError(f"the flattening tolerance must be a positive number, got {tolerance}")
    if ext == ".dxf":
        from quadfront import drawings_dxf

        return drawings_dxf.read_dxf(Path(path), tolerance)
    if ext == ".svg":
        from quadfront import drawings_svg

        return drawings_svg.read_svg(Path(path), tolerance)
    raise DomainError(f"cannot read {path}: not a drawing (.dxf or .svg)")
