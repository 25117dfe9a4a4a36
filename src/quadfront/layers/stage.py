"""Boundary layers as the last stage of `meshing.mesh`: the options, room for the stack, the
split, the boundary tags of the new edges, and a max-min pass on the quads the split distorts."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import quality
from ..errors import OptionError
from ..topology import boundary_edges
from .band import make_room
from .common import interior_ep_count
from .heights import stack_height
from .split import add_layers

#: ``bl_on`` -> the boundary tags that get layers.
LAYER_TARGETS = {"holes": ("hole",), "outer": ("outer",), "all": ("hole", "outer")}


def check_layer_options(n: Any, thickness: Any, growth: Any, on: Any) -> None:
    """Refuse bad boundary-layer options of `meshing.mesh` with an `OptionError`."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0 or n > 100:
        raise OptionError(f"boundary layers must be a whole number from 0 to 100, got {n!r}")
    if thickness is not None and not (isinstance(thickness, (int, float)) and
                                      math.isfinite(thickness) and thickness > 0):
        raise OptionError(f"boundary-layer thickness must be a positive number, got {thickness!r}")
    if not (isinstance(growth, (int, float)) and math.isfinite(growth) and growth > 0):
        raise OptionError(f"boundary-layer growth must be a positive number, got {growth!r}")
    if on not in LAYER_TARGETS:
        raise OptionError(f"--bl-on must be one of {', '.join(LAYER_TARGETS)}, got {on!r}")


def add_layers_to_mesh(points: np.ndarray, quads: np.ndarray, region: np.ndarray,
                       bedges: np.ndarray, btags: np.ndarray, n: int, thickness: float,
                       growth: float, on: str, on_boundary: Any = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                  dict[str, Any]]:
    """Boundary layers (paper §3.1, Fig. 7) on a finished mesh, along its boundary edges
    ``bedges`` tagged (``btags``) as ``on`` asks; returns the new points, quads, region,
    boundary edges and tags, and the layer fields of the mesh's ``info``. ``on_boundary`` maps
    new boundary vertices onto the input boundary (``(j, 2) -> (j, 2)``)."""
    sel = np.isin(btags, LAYER_TARGETS[on])
    if not sel.any():
        raise OptionError(f"the domain has no '{on}' boundary to put layers on")
    before = quality.report(points, quads)

    points0, quads0 = points, quads
    room = make_room(points, quads, region, bedges[sel], stack_height(n, thickness, growth))
    points, quads, region = room.points, room.quads, room.region
    if room.new_id is not None:
        bedges = room.new_id[bedges]
    res = add_layers(points, quads, bedges[sel], n_layers=n, thickness=thickness, growth=growth,
                     region=region, boundary_on_curve=on_boundary)
    nb_all, tags_all = _tagged_boundary(res.quads, res.edge_splits, bedges, btags)
    # the split leaves some interior quads next to a thinned stack distorted (a vertex of the
    # old mesh now flat between a stack and its neighbours): a max-min pass on the vertices
    # the layers did not place or move (the layer vertices, the boundary and the shared curves
    # stay put, so heights and growth are as measured), which never lowers a star's worst
    from ..optimize import optimize_worst

    held = np.ones(len(res.points), bool)
    held[:len(points)] = np.any(res.points[:len(points)] != points, axis=1)
    held[nb_all.ravel()] = True
    layered, _ = optimize_worst(res.points, res.quads, held)
    info = res.report()
    info["aspect_worst_without_layers"] = before["aspect_worst"]
    info["sj_worst_without_layers"] = before["sj_worst"]
    # EPs the layers added, counted against the mesh without layers (the bands included)
    info["layer_eps_added"] = int(interior_ep_count(res.quads, len(res.points))
                                  - interior_ep_count(quads0, len(points0)))
    info["layer_bands"] = room.banded
    info["layer_warning_text"] = room.notes + list(res.warnings)
    info["layer_warnings"] = len(info["layer_warning_text"])
    return layered, res.quads, res.region.astype(np.int32), nb_all.astype(np.int64), \
        tags_all, info


def _tagged_boundary(quads: np.ndarray, edge_splits: dict[tuple[int, int], list[int]],
                     bedges: np.ndarray, btags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The boundary edges of the layered mesh and the shared curves, each with the tag of the
    edge it came from (an edge split by the layers keeps its parent's)."""
    parent = {}
    for (a, b), mids in edge_splits.items():
        chain = [a, *mids, b]
        for u, v in zip(chain[:-1], chain[1:]):
            parent[(min(u, v), max(u, v))] = (min(a, b), max(a, b))
    old = {(min(int(a), int(b)), max(int(a), int(b))): t for (a, b), t in zip(bedges, btags)}
    nb = boundary_edges(quads)
    tags = []
    for a, b in nb:
        e = (min(int(a), int(b)), max(int(a), int(b)))
        tags.append(old.get(parent.get(e, e), "outer"))
    shared = [(a, b) for (a, b), t in zip(bedges, btags) if t == "shared"]
    nb_all = np.vstack([nb, np.array(shared, np.int64).reshape(-1, 2)])
    tags_all = np.array(tags + ["shared"] * len(shared))
    return nb_all, tags_all
