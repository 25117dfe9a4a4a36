"""XDMF in the layout dolfinx reads: ``NAME.xdmf`` (XML) beside ``NAME.h5`` (the arrays).

Three uniform grids in one domain:

- ``mesh``: the quads (``Quadrilateral`` topology, counter-clockwise), the points (``XY``)
  and, when region ids are given, the cell attribute ``region`` (region id, from 0);
- ``cell_tags``: the same quads with the values ``region + 1`` (``quadfront.tags.cell_tags``);
- ``facet_tags``: the tagged edges (``PolyLine`` of 2 nodes) with their values
  (``quadfront.tags.facet_tags``: 1 outer, 2 + j hole j, then shared curves, then other tags).

``Information`` elements ``facet_tag_names`` and ``cell_tag_names`` hold JSON objects name ->
value. In dolfinx::

    with XDMFFile(MPI.COMM_WORLD, "m.xdmf", "r") as f:
        mesh = f.read_mesh(name="mesh")
        mesh.topology.create_connectivity(1, 2)
        cells = f.read_meshtags(mesh, name="cell_tags")
        facets = f.read_meshtags(mesh, name="facet_tags")

h5py is imported only inside functions; both files are written atomically.
"""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from quadfront._files import atomic_path
from quadfront.errors import QuadfrontError
from quadfront.tags import FacetTags, cell_tags

__all__ = ["GRIDS", "is_tagged_layout", "read", "write"]

GRIDS = ("mesh", "cell_tags", "facet_tags")
_H5 = {"geometry": "/Mesh/mesh/geometry", "topology": "/Mesh/mesh/topology",
       "region": "/Mesh/mesh/region", "cell_values": "/MeshTags/cell_tags/Values",
       "facet_topology": "/MeshTags/facet_tags/topology",
       "facet_values": "/MeshTags/facet_tags/Values"}


def write(path: Path, points: np.ndarray, quads: np.ndarray, region: np.ndarray | None,
          facets: FacetTags) -> Path:
    """Write ``path`` (.xdmf) and ``path.with_suffix('.h5')``; return ``path``."""
    import h5py

    path = Path(path)
    h5_path = path.with_suffix(".h5")
    given = region is not None
    region = np.asarray(region if given else np.zeros(len(quads)), np.int32)
    arrays = {
        "geometry": np.ascontiguousarray(points, dtype=np.float64),
        "topology": np.ascontiguousarray(quads, dtype=np.int64),
        "region": region,
        "cell_values": cell_tags(region),
        "facet_topology": np.ascontiguousarray(facets.edges, dtype=np.int64).reshape(-1, 2),
        "facet_values": np.asarray(facets.values, dtype=np.int32),
    }
    cell_names = {f"region{r}": int(r) + 1 for r in np.unique(region).tolist()}
    if not given:
        del arrays["region"]  # the file says no region ids were given (all cells tagged 1)
    text = _xml(h5_path.name, arrays, facets.names, cell_names)
    with atomic_path(h5_path) as tmp_h5, atomic_path(path) as tmp_xml:
        with h5py.File(tmp_h5, "w") as h5:
            for key, data in arrays.items():
                h5.create_dataset(_H5[key], data=data)
        tmp_xml.write_text(text, encoding="utf-8")
    return path


def _xml(h5_name: str, a: dict[str, np.ndarray], facet_names: dict[str, int],
         cell_names: dict[str, int]) -> str:
    root = ET.Element("Xdmf", {"Version": "3.0", "xmlns:xi": "https://www.w3.org/2001/XInclude"})
    domain = ET.SubElement(root, "Domain")
    m, k = len(a["topology"]), len(a["facet_topology"])

    def item(parent: ET.Element, key: str, number: str, precision: int) -> None:
        shape = " ".join(str(s) for s in a[key].shape)
        node = ET.SubElement(parent, "DataItem", {
            "Dimensions": shape, "NumberType": number, "Precision": str(precision),
            "Format": "HDF"})
        node.text = f"{h5_name}:{_H5[key]}"

    def attribute(grid: ET.Element, name: str, key: str) -> None:
        node = ET.SubElement(grid, "Attribute", {"Name": name, "AttributeType": "Scalar",
                                                 "Center": "Cell"})
        item(node, key, "Int", 4)

    mesh = ET.SubElement(domain, "Grid", {"Name": "mesh", "GridType": "Uniform"})
    topo = ET.SubElement(mesh, "Topology", {"TopologyType": "Quadrilateral",
                                            "NumberOfElements": str(m), "NodesPerElement": "4"})
    item(topo, "topology", "Int", 8)
    geom = ET.SubElement(mesh, "Geometry", {"GeometryType": "XY"})
    item(geom, "geometry", "Float", 8)
    if "region" in a:
        attribute(mesh, "region", "region")
    include = "xpointer(/Xdmf/Domain/Grid[@Name='mesh']/Geometry)"
    for name, topo_key, topo_type, nodes, count, values in (
            ("cell_tags", "topology", "Quadrilateral", 4, m, "cell_values"),
            ("facet_tags", "facet_topology", "PolyLine", 2, k, "facet_values")):
        grid = ET.SubElement(domain, "Grid", {"Name": name, "GridType": "Uniform"})
        ET.SubElement(grid, "xi:include", {"xpointer": include})
        topo = ET.SubElement(grid, "Topology", {"TopologyType": topo_type,
                                                "NumberOfElements": str(count),
                                                "NodesPerElement": str(nodes)})
        item(topo, topo_key, "Int", 8)
        attribute(grid, name, values)
    for name, table in (("facet_tag_names", facet_names), ("cell_tag_names", cell_names)):
        ET.SubElement(domain, "Information", {"Name": name, "Value": json.dumps(table)})
    ET.indent(root)
    return ('<?xml version="1.0"?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n'
            + ET.tostring(root, encoding="unicode") + "\n")


def is_tagged_layout(path: Path) -> bool:
    """True when ``path`` is an XDMF file whose domain holds a Grid named ``mesh`` and more."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return False
    domain = root.find("Domain")
    return domain is not None and domain.find("Grid[@Name='mesh']") is not None and \
        len(domain.findall("Grid")) > 1


def read(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Points (n, 2), quads (m, 4) and region (m,) of the ``mesh`` grid of a file ``write``
    wrote (or one laid out the same way, e.g. by dolfinx)."""
    import h5py

    path = Path(path)
    try:
        grid = ET.parse(path).getroot().find("Domain/Grid[@Name='mesh']")
        topo = grid.find("Topology")
        kind = (topo.get("TopologyType") or topo.get("Type") or "").lower()
        if kind != "quadrilateral":
            raise QuadfrontError(f"cannot read '{path}': the mesh grid holds {kind} cells; "
                                 "quadfront handles quads only")
        quads = _dataset(path, topo.find("DataItem")).astype(np.int64).reshape(-1, 4)
        points = _dataset(path, grid.find("Geometry/DataItem"))
        attr = grid.find("Attribute[@Name='region']/DataItem")
        region = None if attr is None else _dataset(path, attr).astype(np.int32).reshape(-1)
    except (AttributeError, KeyError, OSError, ValueError, h5py.h5.Error) as exc:
        raise QuadfrontError(f"cannot read '{path}': {exc}") from exc
    return points, quads, region


def _dataset(path: Path, item: ET.Element) -> np.ndarray:
    """The array of a DataItem: inline XML numbers, or an ``file.h5:/path`` HDF reference."""
    import h5py

    dims = [int(d) for d in (item.get("Dimensions") or "").split()]
    text = (item.text or "").strip()
    if (item.get("Format") or "XML").upper() == "HDF":
        name, _, inner = text.partition(":")
        with h5py.File(path.parent / name, "r") as h5:
            data = np.asarray(h5[inner])
    else:
        data = np.array(text.split(), dtype=np.float64)
    return data.reshape(dims) if dims else data
