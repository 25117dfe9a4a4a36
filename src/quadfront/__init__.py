"""quadfront: all-quadrilateral meshes of planar domains (SRL-assisted advancing front).

    import quadfront
    m = quadfront.mesh("domain.geojson", size=0.05)
    m.write("out.vtu"); m.quality(); m.plot()

Importing quadfront loads numpy, shapely and the engine's numba kernels; meshio and matplotlib
load only when a mesh is written, read or plotted.
"""
from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from quadfront import examples, sizing
from quadfront.domain import Domain, Region, load
from quadfront.errors import (
    DomainError,
    MeshingError,
    OptionError,
    QuadfrontError,
    SizeError,
    WeightsError,
)

# The function `mesh` replaces the submodule of the same name as the package attribute:
# The meshing verb lives in quadfront.meshing; `quadfront.mesh` is the function.
from quadfront.meshing import POLICIES, Mesh, mesh
from quadfront.quality import report as quality_report
from quadfront.validate import check

try:
    __version__ = version("quadfront")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "POLICIES",
    "Domain",
    "DomainError",
    "Mesh",
    "MeshingError",
    "OptionError",
    "QuadfrontError",
    "Region",
    "SizeError",
    "WeightsError",
    "__version__",
    "check",
    "examples",
    "load",
    "mesh",
    "quality_report",
    "sizing",
]
