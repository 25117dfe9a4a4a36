"""Mesh files: meshio formats chosen by extension, plus our own Abaqus ``.inp`` writer and reader
and the dolfinx-layout ``.xdmf`` (``quadfront.xdmf``: an ``.h5`` beside it, cell and facet tags).

This is the only module that imports meshio. Every write is atomic: the file is written under a
temporary name in the target directory and renamed into place, so a failure leaves no partial file.
The region id of each quad travels as cell data ``region`` (or the format's native cell tag).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import meshio
import numpy as np

from quadfront._files import atomic_path
from quadfront.errors import OptionError, QuadfrontError
from quadfront.topology import boundary_edges

__all__ = ["SUPPORTED_EXTENSIONS", "check_extension", "files_written", "read", "to_meshio",
           "write"]


@dataclass(frozen=True)
class _Format:
    """How one extension is written through meshio."""

    file_format: str
    region_key: str | None  # cell-data name carrying the region id; None: the format has none
    region_offset: int = 0  # stored tag = region + offset (formats whose tags must be positive)
    dim: int = 3  # coordinates written: 3 (z = 0) or 2
    always_tagged: bool = False  # every cell carries a tag; without regions we write region 0
    kwargs: dict[str, Any] = field(default_factory=dict)


_FORMATS: dict[str, _Format] = {
    ".vtu": _Format("vtu", "region"),
    ".vtk": _Format("vtk", "region"),
    # Binary: meshio 5.3 writes ASCII ElementData with repr(), which numpy 2 breaks.
    ".msh": _Format("gmsh22", "region", kwargs={"binary": True}),
    ".xmf": _Format("xdmf", "region", dim=2, kwargs={"data_format": "XML"}),
    ".med": _Format("med", "region", dim=2),
    ".mesh": _Format("medit", "medit:ref", dim=2, always_tagged=True),
    ".meshb": _Format("medit", "medit:ref", dim=2, always_tagged=True),
    ".vol": _Format("netgen", "netgen:index", dim=2, always_tagged=True),
    ".su2": _Format("su2", None, dim=2),  # su2 tags mark boundary elements only
    ".avs": _Format("avsucd", "avsucd:material", always_tagged=True),
    ".dat": _Format("tecplot", "region", dim=2),
    ".tec": _Format("tecplot", "region", dim=2),
    ".mdpa": _Format("mdpa", None),
    ".post": _Format("permas", None),
    ".dato": _Format("permas", None),
    ".obj": _Format("obj", None),
    ".ply": _Format("ply", None),
}

SUPPORTED_EXTENSIONS: tuple[str, ...] = (*_FORMATS, ".inp", ".xdmf")

# Cell-data names a reader accepts as the region id, with the offset the writer added.
_REGION_KEYS: tuple[tuple[str, int], ...] = (
    ("region", 0),
    ("medit:ref", 0),
    ("netgen:index", 0),
    ("avsucd:material", 0),
    ("nastran:ref", 1),
)

# Readers by extension: meshio's public per-format ``read`` functions. (``meshio.read`` prints
# and calls sys.exit on a file it cannot parse; these raise instead.) Gmsh before ANSYS for .msh.
_READERS: dict[str, tuple[Callable[[str], meshio.Mesh], ...]] = {
    ".vtu": (meshio.vtu.read,),
    ".vtk": (meshio.vtk.read,),
    ".msh": (meshio.gmsh.read, meshio.ansys.read),
    ".xdmf": (meshio.xdmf.read,),
    ".xmf": (meshio.xdmf.read,),
    ".med": (meshio.med.read,),
    ".mesh": (meshio.medit.read,),
    ".meshb": (meshio.medit.read,),
    ".vol": (meshio.netgen.read,),
    ".vol.gz": (meshio.netgen.read,),
    ".su2": (meshio.su2.read,),
    ".avs": (meshio.avsucd.read,),
    ".dat": (meshio.tecplot.read,),
    ".tec": (meshio.tecplot.read,),
    ".mdpa": (meshio.mdpa.read,),
    ".post": (meshio.permas.read,),
    ".post.gz": (meshio.permas.read,),
    ".dato": (meshio.permas.read,),
    ".dato.gz": (meshio.permas.read,),
    ".obj": (meshio.obj.read,),
    ".ply": (meshio.ply.read,),
    ".off": (meshio.off.read,),
    ".stl": (meshio.stl.read,),
    ".bdf": (meshio.nastran.read,),
    ".fem": (meshio.nastran.read,),
    ".nas": (meshio.nastran.read,),
    ".e": (meshio.exodus.read,),
    ".exo": (meshio.exodus.read,),
    ".ex2": (meshio.exodus.read,),
    ".cgns": (meshio.cgns.read,),
    ".ugrid": (meshio.ugrid.read,),
    ".h5m": (meshio.h5m.read,),
}

# meshio cell types of lower dimension that a quad mesh file may carry (boundary lines, points).
_IGNORED_CELL_TYPES = frozenset({"vertex", "line", "line3"})

_SET_ITEMS_PER_LINE = 16


def check_extension(path: str | os.PathLike[str]) -> str:
    """Return the lower-case extension of ``path`` if quadfront can write it, else raise OptionError."""
    ext = Path(path).suffix.lower()
    if ext not in SUPPORTED_EXTENSIONS:
        shown = f"'{ext}'" if ext else "(none)"
        raise OptionError(
            f"unknown output extension {shown} (supported: {', '.join(SUPPORTED_EXTENSIONS)})"
        )
    return ext


def files_written(path: str | os.PathLike[str]) -> list[Path]:
    """The files ``write(path, ...)`` makes: ``path``, and for ``.xdmf`` its ``.h5`` beside it."""
    path = Path(path)
    return [path, path.with_suffix(".h5")] if path.suffix.lower() == ".xdmf" else [path]


def to_meshio(
    points: np.ndarray, quads: np.ndarray, region: np.ndarray | None = None
) -> meshio.Mesh:
    """Return a ``meshio.Mesh`` with 3D points (z = 0), one quad block and cell data ``region``."""
    points, quads, region = _checked(points, quads, region)
    cell_data = {} if region is None else {"region": [region]}
    return meshio.Mesh(_with_z(points), [("quad", quads)], cell_data=cell_data)


def write(
    path: str | os.PathLike[str],
    points: np.ndarray,
    quads: np.ndarray,
    *,
    region: np.ndarray | None = None,
    boundary_edges: np.ndarray | None = None,
    boundary_tag: np.ndarray | None = None,
    domain: Any = None,
    node_sets: dict[str, np.ndarray] | None = None,
    lines: tuple[np.ndarray, np.ndarray, list[str]] | None = None,
) -> Path:
    """Write a quad mesh to ``path`` in the format its extension names; return the path.

    ``boundary_edges`` (k, 2) and ``boundary_tag`` (k,) of str become Abaqus node sets
    (``NS_<TAG>`` per tag, ``NS_BOUNDARY`` for all), and so do ``node_sets`` (name -> vertex
    ids: ``NS_<NAME>``, the embedded constraints). ``.xdmf`` gets cell tags and facet tags
    (``quadfront.tags``: the rings named from ``domain`` when given) in the layout dolfinx
    reads, with the arrays in an ``.h5`` file beside it; other formats store only ``region``,
    and ``lines`` = (edges (k, 2), tag (k,)): the embedded curves' edges as line cells with cell
    data ``constraint`` (the tag; -1 on the quads) where the format holds mixed cells (.vtu,
    .vtk; .msh as physical line groups 1, 2, ... named after ``node_sets``' order).
    """
    path = Path(path)
    ext = check_extension(path)
    points, quads, region = _checked(points, quads, region)
    if ext == ".xdmf":
        from quadfront import xdmf
        from quadfront.tags import facet_tags

        edges, tags = _checked_boundary(boundary_edges, boundary_tag, quads, len(points))
        facets = facet_tags(points, quads, region, boundary_edges=edges, boundary_tag=tags,
                            domain=domain)
        return xdmf.write(path, points, quads, region, facets)
    if ext == ".inp":
        edges, tags = _checked_boundary(boundary_edges, boundary_tag, quads, len(points))
        with atomic_path(path) as tmp, open(tmp, "w", encoding="ascii", newline="\n") as fh:
            fh.writelines(_abaqus_lines(points, quads, region, edges, tags))
            for name, ids in (node_sets or {}).items():
                fh.write(f"*Nset, nset=NS_{name}\n")
                fh.writelines(_id_lines(np.asarray(ids, np.int64) + 1))
        return path

    fmt = _FORMATS[ext]
    coords = _with_z(points) if fmt.dim == 3 else points
    cells = quads.astype(np.int32) if len(points) < 2**31 else quads  # PLY has no int64
    mesh = meshio.Mesh(coords, [("quad", cells)], cell_data=_cell_data(fmt, region, len(quads)))
    if lines is not None and ext in (".vtu", ".vtk", ".msh"):
        _add_lines(mesh, *lines)
    with atomic_path(path) as tmp:
        try:
            meshio.write(tmp, mesh, file_format=fmt.file_format, **fmt.kwargs)
        except meshio.WriteError as exc:
            raise QuadfrontError(f"cannot write '{path}': {exc}") from exc
    return path


def _cell_data(
    fmt: _Format, region: np.ndarray | None, n_quads: int
) -> dict[str, list[np.ndarray]]:
    """The region id under the format's cell-data name (Gmsh also gets its physical tags)."""
    cell_data: dict[str, list[np.ndarray]] = {}
    if region is None and fmt.always_tagged:
        region = np.zeros(n_quads, dtype=np.int32)
    if region is not None and fmt.region_key is not None:
        cell_data[fmt.region_key] = [region + fmt.region_offset]
    if fmt.file_format == "gmsh22":
        # Gmsh shows physical groups 1, 2, ...; meshio warns when the tags are missing.
        tag = np.ones(n_quads, dtype=np.int32) if region is None else region + 1
        cell_data["gmsh:physical"] = [tag]
        cell_data["gmsh:geometrical"] = [tag]
        if region is not None:
            cell_data["region"] = [region.astype(np.float64)]  # ElementData is float
    return cell_data


def _add_lines(mesh: meshio.Mesh, edges: np.ndarray, tag: np.ndarray, names: list[str]) -> None:
    """Append the constraint edges as a line block; every cell-data array gets its values.

    Gmsh: physical line groups 1, 2, ... per name; meshio cannot read ElementData back from a
    file of two cell blocks, so the regions travel only as physical surfaces ``region_<r>``
    (tag r + 1, which `read` takes back)."""
    edges = np.asarray(edges, np.int64).reshape(-1, 2)
    tag = np.asarray(tag, np.int64)
    unique = list(dict.fromkeys(names))
    group = np.array([unique.index(n) + 1 for n in names], np.int64)
    mesh.cells.append(meshio.CellBlock("line", edges.astype(mesh.cells[0].data.dtype)))
    gmsh = "gmsh:physical" in mesh.cell_data
    if gmsh:
        mesh.cell_data.pop("region", None)
        regions = np.unique(mesh.cell_data["gmsh:physical"][0]) - 1
        mesh.field_data = {**{f"region_{r}": np.array([r + 1, 2]) for r in regions.tolist()},
                           **{n: np.array([k + 1, 1]) for k, n in enumerate(unique)}}
    for key, arrays in mesh.cell_data.items():
        fill = group[tag] if key.startswith("gmsh:") else np.full(len(edges), -1)
        arrays.append(fill.astype(arrays[0].dtype))
    mesh.cell_data["constraint"] = [np.full(len(mesh.cells[0].data), -1, np.int32),
                                    tag.astype(np.int32)]
    if gmsh:
        mesh.cell_data.pop("constraint")


def read(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read a quad mesh; return points (n, 2) float64, quads (m, 4) int64, region (m,) int32 or None."""
    path = Path(path)
    if not path.is_file():
        raise QuadfrontError(f"cannot read '{path}': no such file")
    if path.suffix.lower() == ".inp":
        points, quads, region = _read_abaqus(path)
    elif path.suffix.lower() in (".xdmf", ".xmf") and _xdmf().is_tagged_layout(path):
        points, quads, region = _xdmf().read(path)
    else:
        points, quads, region = _read_meshio(path)
    return _planar(points, path), quads, region


# --- checks ------------------------------------------------------------------------------------


def _checked(
    points: np.ndarray, quads: np.ndarray, region: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Return the arrays as float64 (n, 2), int64 (m, 4), int32 (m,); raise on bad shapes or ids."""
    points = np.asarray(points, dtype=np.float64)
    quads = np.asarray(quads)
    if points.ndim != 2 or points.shape[1] != 2:
        raise QuadfrontError(f"points must have shape (n, 2), got {points.shape}")
    if quads.size == 0:
        quads = quads.reshape(0, 4)
    if quads.ndim != 2 or quads.shape[1] != 4 or not np.issubdtype(quads.dtype, np.integer):
        raise QuadfrontError(f"quads must be integers of shape (m, 4), got {quads.shape}")
    quads = quads.astype(np.int64, copy=False)
    if quads.size and (quads.min() < 0 or quads.max() >= len(points)):
        raise QuadfrontError(
            f"quads refer to vertices {quads.min()}..{quads.max()} but there are {len(points)}"
        )
    if region is not None:
        region = np.asarray(region)
        if region.shape != (len(quads),) or not np.issubdtype(region.dtype, np.integer):
            raise QuadfrontError(
                f"region must be integers of shape ({len(quads)},), got {region.shape}"
            )
        region = region.astype(np.int32, copy=False)
    return points, quads, region


def _checked_boundary(
    edges: np.ndarray | None, tags: np.ndarray | None, quads: np.ndarray, n_points: int
) -> tuple[np.ndarray, np.ndarray | None]:
    """Return boundary edges (given, or the edges used by one quad only) and their tags."""
    if edges is None:
        if tags is not None:
            raise QuadfrontError("boundary_tag given without boundary_edges")
        return boundary_edges(quads), None
    edges = np.asarray(edges).reshape(-1, 2).astype(np.int64)
    if edges.size and (edges.min() < 0 or edges.max() >= n_points):
        raise QuadfrontError(
            f"boundary_edges refer to vertices {edges.min()}..{edges.max()} "
            f"but there are {n_points}"
        )
    if tags is not None:
        tags = np.asarray(tags, dtype=str)
        if tags.shape != (len(edges),):
            raise QuadfrontError(f"boundary_tag must have shape ({len(edges)},), got {tags.shape}")
    return edges, tags


def _with_z(points: np.ndarray) -> np.ndarray:
    return np.column_stack([points, np.zeros(len(points))])


def _planar(points: np.ndarray, path: Path) -> np.ndarray:
    """Drop a zero z column; refuse a mesh that is not in the plane z = const."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise QuadfrontError(f"cannot read '{path}': points have shape {points.shape}")
    if points.shape[1] == 3 and len(points):
        z = points[:, 2]
        extent = float(np.ptp(points[:, :2], axis=0).max()) if len(points) > 1 else 0.0
        if np.ptp(z) > 1e-9 * max(extent, 1e-300):
            raise QuadfrontError(
                f"'{path}' is not planar: z ranges over [{z.min():.6g}, {z.max():.6g}]"
            )
    return np.ascontiguousarray(points[:, :2])


def _xdmf() -> Any:
    from quadfront import xdmf

    return xdmf


# --- meshio reading ----------------------------------------------------------------------------


def _read_meshio(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    mesh = _meshio_read(path)
    others = [(b.type, len(b.data)) for b in mesh.cells if b.type not in _IGNORED_CELL_TYPES]
    bad = [(t, n) for t, n in others if t != "quad" and n > 0]
    if bad:
        listed = ", ".join(f"{n} {t}" for t, n in bad)
        raise QuadfrontError(f"mesh has {listed} cells; quadfront handles quads only")
    blocks = [i for i, b in enumerate(mesh.cells) if b.type == "quad"]
    if not blocks:
        raise QuadfrontError(f"cannot read '{path}': the file holds no quad cells")
    quads = np.concatenate([mesh.cells[i].data for i in blocks]).astype(np.int64)
    return mesh.points, quads, _meshio_region(mesh, blocks)


def _meshio_read(path: Path) -> meshio.Mesh:
    """Read with meshio's reader for the extension; any failure becomes one QuadfrontError line."""
    suffixes = [x.lower() for x in path.suffixes]
    ext = "".join(suffixes[-2:]) if "".join(suffixes[-2:]) in _READERS else path.suffix.lower()
    readers = _READERS.get(ext)
    if readers is None:
        raise QuadfrontError(f"cannot read '{path}': unknown mesh format '{ext}'")
    first_error: Exception | None = None
    for reader in readers:
        try:
            return reader(str(path))
        except Exception as exc:  # noqa: BLE001 (meshio parsers raise anything on bad files)
            first_error = first_error or exc
    text = str(first_error).strip()
    reason = text.splitlines()[0] if text else type(first_error).__name__
    raise QuadfrontError(f"cannot read '{path}': {reason}") from first_error


def _meshio_region(mesh: meshio.Mesh, blocks: list[int]) -> np.ndarray | None:
    """The region ids of the quad blocks from the first cell-data name that carries them."""
    keys = _REGION_KEYS
    if any(name.startswith("region_") for name in mesh.field_data):  # written by _add_lines
        keys = (*keys, ("gmsh:physical", 1))
    for key, offset in keys:
        data = mesh.cell_data.get(key)
        if data is None:
            continue
        values = np.concatenate([np.asarray(data[i]).reshape(-1) for i in blocks])
        return np.rint(values).astype(np.int32) - offset
    return None


# --- Abaqus ------------------------------------------------------------------------------------


def _abaqus_lines(
    points: np.ndarray,
    quads: np.ndarray,
    region: np.ndarray | None,
    edges: np.ndarray,
    tags: np.ndarray | None,
) -> Iterator[str]:
    """The lines of an Abaqus input file: nodes, CPS4R elements, region elsets, boundary nsets."""
    yield "*Heading\n"
    yield f"quadfront mesh: {len(points)} nodes, {len(quads)} CPS4R elements\n"
    yield "*Node\n"
    for i, (x, y) in enumerate(points.tolist(), start=1):
        yield f"{i}, {_abaqus_float(x)}, {_abaqus_float(y)}\n"
    yield "*Element, type=CPS4R\n"
    for i, (a, b, c, d) in enumerate((quads + 1).tolist(), start=1):
        yield f"{i}, {a}, {b}, {c}, {d}\n"
    if len(quads):
        yield "*Elset, elset=EALL, generate\n"
        yield f"1, {len(quads)}, 1\n"
    if region is not None:
        for r in np.unique(region).tolist():
            name = f"REGION_{r}" if r >= 0 else f"REGION_M{-r}"
            yield f"*Elset, elset={name}\n"
            yield from _id_lines(np.flatnonzero(region == r) + 1)
    yield "*Nset, nset=NS_BOUNDARY\n"
    yield from _id_lines(np.unique(edges) + 1)
    if tags is not None:
        for tag in sorted(set(tags.tolist())):
            name = "NS_" + (re.sub(r"[^A-Za-z0-9_]", "_", tag).upper() or "UNTAGGED")
            yield f"*Nset, nset={name}\n"
            yield from _id_lines(np.unique(edges[tags == tag]) + 1)


def _abaqus_float(x: float) -> str:
    """``repr(x)`` (exact), shortened to the 20 characters a field may have in CalculiX (which
    refuses ``1.8601615145964287e-14``): 14 significant digits then, at least."""
    s = repr(x)
    digits = 13
    while len(s) > 20:
        s = f"{x:.{digits}e}"
        digits -= 1
    return s


def _id_lines(ids: np.ndarray) -> Iterator[str]:
    ids = ids.tolist()
    for start in range(0, len(ids), _SET_ITEMS_PER_LINE):
        yield ", ".join(map(str, ids[start : start + _SET_ITEMS_PER_LINE])) + "\n"


# Abaqus 4-node quadrilateral element families (CPS4R, CPE4, CAX4R, S4R, M3D4, ...).
_ABAQUS_QUAD = re.compile(r"^(CPS|CPE|CPEG|CAX|CGAX|S|M3D|SFM3D|R3D|DC2D|DCAX)4[A-Z]*$")


def _read_abaqus(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read nodes, 4-node quad elements and REGION_<k> elsets of an Abaqus input file."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise QuadfrontError(f"cannot read '{path}': {exc.strerror or exc}") from exc
    try:
        return _parse_abaqus(text)
    except (ValueError, IndexError) as exc:
        raise QuadfrontError(f"cannot read '{path}': malformed Abaqus data ({exc})") from exc


def _parse_abaqus(text: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    node_blocks: list[np.ndarray] = []  # rows: id, x, y[, z]
    element_blocks: list[np.ndarray] = []  # rows: id, n1, n2, n3, n4
    others: dict[str, int] = {}  # non-quad element type -> count
    elsets: dict[str, list[np.ndarray]] = {}
    for keyword, params, data in _abaqus_sections(text):
        if keyword == "include":
            raise QuadfrontError("Abaqus *Include is not supported; inline the included file")
        if keyword == "node":
            node_blocks.append(_numbers(data, float))
        elif keyword == "element":
            kind = params.get("type", "").upper()
            block = _numbers(data, int) if data else np.zeros((0, 5), dtype=np.int64)
            if not _ABAQUS_QUAD.match(kind) or block.shape[1] != 5:
                others[kind] = others.get(kind, 0) + len(data)
                continue
            element_blocks.append(block)
            if "elset" in params:
                elsets.setdefault(params["elset"].upper(), []).append(block[:, 0])
        elif keyword == "elset":
            ids = _elset_ids(data, generate="generate" in params)
            elsets.setdefault(params.get("elset", "").upper(), []).append(ids)

    if others:
        listed = ", ".join(f"{n} {t or 'untyped'}" for t, n in others.items())
        raise QuadfrontError(f"mesh has {listed} cells; quadfront handles quads only")
    if not element_blocks:
        raise QuadfrontError("the file holds no quad elements")
    if not node_blocks:
        raise QuadfrontError("the file holds no *Node data")
    width = max(b.shape[1] for b in node_blocks)
    nodes = np.vstack([np.pad(b, ((0, 0), (0, width - b.shape[1]))) for b in node_blocks])
    elements = np.vstack(element_blocks)
    node_ids = nodes[:, 0].astype(np.int64)
    order = np.argsort(node_ids, kind="stable")
    sorted_ids = node_ids[order]
    if np.any(sorted_ids[1:] == sorted_ids[:-1]):
        raise QuadfrontError("Abaqus file defines a node id twice")
    connectivity = elements[:, 1:]
    pos = np.minimum(np.searchsorted(sorted_ids, connectivity), len(sorted_ids) - 1)
    missing = sorted_ids[pos] != connectivity
    if missing.any():
        raise QuadfrontError(f"an element refers to undefined node {connectivity[missing][0]}")
    quads = order[pos].astype(np.int64)
    return nodes[:, 1:], quads, _abaqus_region(elements[:, 0], elsets)


def _abaqus_region(
    element_ids: np.ndarray, elsets: dict[str, list[np.ndarray]]
) -> np.ndarray | None:
    """Region ids from elsets REGION_<k> (REGION_M<k> is -k); -1 where an element has none."""
    region = np.full(len(element_ids), -1, dtype=np.int32)
    order = np.argsort(element_ids)
    found = False
    for name, parts in elsets.items():
        match = re.fullmatch(r"REGION_(M?)(\d+)", name)
        if not match:
            continue
        found = True
        members = np.concatenate(parts)
        pos = np.minimum(np.searchsorted(element_ids[order], members), len(order) - 1)
        hit = element_ids[order][pos] == members
        region[order[pos[hit]]] = (-1 if match.group(1) else 1) * int(match.group(2))
    return region if found else None


def _abaqus_sections(text: str) -> Iterator[tuple[str, dict[str, str], list[str]]]:
    """Yield (keyword, parameters, data lines) per keyword block; comments dropped."""
    keyword, params, data = "", {}, []
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("**"):
            continue
        if line.startswith("*"):
            if keyword:
                yield keyword, params, data
            head, *rest = line[1:].split(",")
            keyword = head.strip().lower()
            params = {}
            for tok in rest:
                key, _, value = tok.partition("=")
                if key.strip():
                    params[key.strip().lower()] = value.strip()
            data = []
        elif data and data[-1].endswith(","):
            data[-1] += line  # continuation of the previous data line
        else:
            data.append(line)
    if keyword:
        yield keyword, params, data


def _numbers(lines: list[str], kind: type) -> np.ndarray:
    """Parse comma-separated rows of equal length into a 2D array."""
    rows = [[kind(v) for v in line.split(",") if v.strip()] for line in lines]
    widths = {len(r) for r in rows}
    if len(widths) > 1:
        raise ValueError(f"rows of {sorted(widths)} values in one block")
    return np.array(rows, dtype=np.float64 if kind is float else np.int64).reshape(len(rows), -1)


def _elset_ids(lines: list[str], *, generate: bool) -> np.ndarray:
    """Element ids of an *Elset block (names of other sets are skipped)."""
    tokens = [t.strip() for line in lines for t in line.split(",") if t.strip()]
    if generate:
        ids = []
        for start in range(0, len(tokens), 3):
            first, last, step = (int(v) for v in (tokens[start : start + 3] + ["1"])[:3])
            ids.extend(range(first, last + 1, step))
        return np.array(ids, dtype=np.int64)
    return np.array([int(t) for t in tokens if t.lstrip("-").isdigit()], dtype=np.int64)
