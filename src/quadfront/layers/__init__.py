"""Boundary layers by splitting the quads along chosen boundaries (paper §3.1, Fig. 7).

The paper's four split templates, applied to an existing all-quad mesh. The paper repeats the
split once per layer; here the whole stack of ``N`` layers is inserted at once, with the
topology of ``N`` repeated splits and every layer placed exactly: the layer lines sit at
cumulative heights ``T, T + T G, T + T G + T G^2, ...`` above the boundary.

Where what lives:

- `split` -- `add_layers`: the attempts, each building rays, stacks and split cells, until
  every new quad is strictly convex and counter-clockwise;
- `selection` -- which boundary edges carry layers, the fan of quads around each of their
  vertices, giving up on edges (shortening a chain, leaving a loop out) with a warning;
- `rays` -- the stacks' directions (leaning toward the averaged inward normal; one shared
  stack, a merged template (b), where the boundary is nearly straight) and the room for them;
- `heights` -- the nominal stack, thinned to its room (the growth first, then the first
  height), graded along the boundary; `layer_heights_report` measures a mesh's;
- `templates` -- the split templates (a), (b), (c), (d);
- `band` -- `make_room`: a band of one quad row where the first row is too thin for the stack,
  the annulus beside it re-meshed by the advancing front;
- `stage` -- the layers as the last stage of `meshing.mesh`: options, room, split, boundary
  tags, a max-min pass.

Conventions follow `docs/internals.md`: points ``(n, 2)`` float64, quads ``(m, 4)`` int64 CCW.
A selected boundary edge ``(a, b)`` is oriented as in its quad (the domain on its left).
"""
from __future__ import annotations

from .band import BAND_MARGIN, RoomResult, make_room
from .common import MIN_SCALED_JACOBIAN
from .heights import GRADING, layer_heights_report, stack_height
from .rays import MERGE_MAX_ANGLE, MERGE_SLIVER, ROOM_FRACTION
from .split import LayerResult, add_layers
from .stage import LAYER_TARGETS, add_layers_to_mesh, check_layer_options
from .templates import D_OVER_C

__all__ = ["BAND_MARGIN", "D_OVER_C", "GRADING", "LAYER_TARGETS", "MERGE_MAX_ANGLE",
           "MERGE_SLIVER", "MIN_SCALED_JACOBIAN", "ROOM_FRACTION", "LayerResult", "RoomResult",
           "add_layers", "add_layers_to_mesh", "check_layer_options", "layer_heights_report",
           "make_room", "stack_height"]
