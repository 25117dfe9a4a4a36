"""Meshes for finite-element solvers: a scikit-fem ``MeshQuad`` with named boundaries and
subdomains (the names and numbering of ``quadfront.tags``).

scikit-fem is optional (``pip install quadfront[fem]``) and imported only here, inside
functions.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from quadfront.errors import QuadfrontError
from quadfront.tags import FacetTags

__all__ = ["to_skfem"]


def _skfem() -> Any:
    try:
        import skfem
    except ImportError:
        raise QuadfrontError("to_skfem needs scikit-fem: pip install scikit-fem "
                             "(or quadfront[fem])") from None
    return skfem


def to_skfem(points: np.ndarray, quads: np.ndarray, region: np.ndarray, facets: FacetTags) -> Any:
    """A ``skfem.MeshQuad`` of the mesh, with ``boundaries`` (name -> facet indices, the names
    of ``facets``: "outer", "hole0", ..., "shared0_1" for the interior facets between regions
    0 and 1) and ``subdomains`` ("region0", ... -> element indices).

    Every name of ``facets`` is a key, with an empty array where no edge carries it.
    """
    skfem = _skfem()
    points = np.asarray(points, dtype=np.float64)
    quads = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
    base = skfem.MeshQuad(np.ascontiguousarray(points.T), np.ascontiguousarray(quads.T))
    n = len(points)
    fkeys = np.sort(base.facets, axis=0)
    fkeys = fkeys[0].astype(np.int64) * n + fkeys[1]
    order = np.argsort(fkeys)
    e = np.sort(facets.edges, axis=1)
    ekeys = e[:, 0] * n + e[:, 1]
    pos = np.searchsorted(fkeys[order], ekeys)
    pos = np.minimum(pos, len(order) - 1)
    found = fkeys[order][pos] == ekeys
    if not found.all():
        a, b = facets.edges[np.flatnonzero(~found)[0]]
        raise QuadfrontError(f"tagged edge ({a}, {b}) is not an edge of the mesh")
    facet_id = order[pos].astype(np.int32)
    boundaries = {name: np.sort(facet_id[facets.values == value])
                  for name, value in facets.names.items()}
    region = np.asarray(region).reshape(-1)
    subdomains = {f"region{r}": np.flatnonzero(region == r).astype(np.int32)
                  for r in np.unique(region).tolist()}
    return base.with_boundaries(boundaries).with_subdomains(subdomains)
