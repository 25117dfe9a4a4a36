"""Mesh files: every supported extension round-trips, Abaqus structure, atomic writes, bad input."""

from __future__ import annotations

import os
import re
from pathlib import Path

import meshio
import numpy as np
import pytest

from quadfront import io
from quadfront.errors import OptionError, QuadfrontError

# Formats that store no per-cell region id (su2 tags mark boundary elements only).
NO_REGION = {".su2", ".mdpa", ".post", ".dato", ".obj", ".ply"}
# Region id as meshio reads it back: cell-data name and the offset the writer added.
REGION_KEY = {
    ".mesh": ("medit:ref", 0),
    ".meshb": ("medit:ref", 0),
    ".vol": ("netgen:index", 0),
    ".avs": ("avsucd:material", 0),
}
# .xdmf is quadfront's own writer (the dolfinx layout: several grids, which meshio cannot read)
MESHIO_EXTENSIONS = [e for e in io.SUPPORTED_EXTENSIONS if e not in (".inp", ".xdmf")]


def grid_with_hole() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A 4 x 3 grid of CCW quads without cell (1, 1): two regions, a hole, a shared line x = 2."""
    nx, ny = 4, 3
    xs, ys = np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0))
    points = np.column_stack([xs.ravel(), ys.ravel()])
    points = points * [0.1, 0.3] + [1.0 / 3.0, -2.0 / 7.0]  # coordinates without short decimals
    quads, region = [], []
    for j in range(ny):
        for i in range(nx):
            if (i, j) == (1, 1):
                continue
            a = j * (nx + 1) + i
            quads.append([a, a + 1, a + nx + 2, a + nx + 1])
            region.append(0 if i < 2 else 1)
    quads = np.array(quads)
    region = np.array(region, dtype=np.int32)

    row, col = np.divmod(np.arange(len(points)), nx + 1)
    edges, tags = [], []
    pairs = np.stack([quads, np.roll(quads, -1, axis=1)], axis=2).reshape(-1, 2)
    keys, counts = np.unique(np.sort(pairs, axis=1), axis=0, return_counts=True)
    for (a, b), count in zip(keys.tolist(), counts.tolist(), strict=True):
        vertical = col[a] == col[b]
        on_box = (vertical and col[a] in (0, nx)) or (not vertical and row[a] in (0, ny))
        if count == 1:
            edges.append((a, b))
            tags.append("outer" if on_box else "hole")
        elif vertical and col[a] == 2:
            edges.append((a, b))
            tags.append("shared")
    return points, quads, region, np.array(edges), np.array(tags)


@pytest.fixture
def mesh() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return grid_with_hole()


def listing(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


# --- round trips -------------------------------------------------------------------------------


@pytest.mark.parametrize("ext", MESHIO_EXTENSIONS)
def test_meshio_round_trip(tmp_path: Path, mesh, ext: str) -> None:
    points, quads, region, _, _ = mesh
    out = io.write(tmp_path / f"m{ext}", points, quads, region=region)
    assert out == tmp_path / f"m{ext}"
    assert listing(tmp_path) == [f"m{ext}"]  # no temporary or sidecar file left

    back = meshio.read(out, file_format="gmsh" if ext == ".msh" else None)  # not ANSYS
    np.testing.assert_allclose(back.points[:, :2], points, rtol=1e-12, atol=1e-15)
    if back.points.shape[1] == 3:
        assert np.all(back.points[:, 2] == 0.0)
    assert [b.type for b in back.cells] == ["quad"]
    np.testing.assert_array_equal(back.cells[0].data, quads)
    if ext not in NO_REGION:
        key, offset = REGION_KEY.get(ext, ("region", 0))
        np.testing.assert_array_equal(np.asarray(back.cell_data[key][0]) - offset, region)


@pytest.mark.parametrize("ext", io.SUPPORTED_EXTENSIONS)
def test_read_round_trip(tmp_path: Path, mesh, ext: str) -> None:
    points, quads, region, _, _ = mesh
    io.write(tmp_path / f"m{ext}", points, quads, region=region)
    p, q, r = io.read(tmp_path / f"m{ext}")
    assert p.shape == points.shape and p.dtype == np.float64
    np.testing.assert_allclose(p, points, rtol=1e-12, atol=1e-15)
    assert q.dtype == np.int64
    np.testing.assert_array_equal(q, quads)
    if ext in NO_REGION:
        assert r is None
    else:
        assert r is not None and r.dtype == np.int32
        np.testing.assert_array_equal(r, region)


@pytest.mark.parametrize("ext", [".vtu", ".msh", ".xdmf", ".inp"])
def test_without_region_reads_none(tmp_path: Path, mesh, ext: str) -> None:
    points, quads, _, _, _ = mesh
    io.write(tmp_path / f"m{ext}", points, quads)
    _, q, r = io.read(tmp_path / f"m{ext}")
    np.testing.assert_array_equal(q, quads)
    assert r is None


def test_xmf_has_no_sidecar_and_xdmf_its_h5(tmp_path: Path, mesh) -> None:
    points, quads, region, _, _ = mesh
    io.write(tmp_path / "m.xmf", points, quads, region=region)
    assert listing(tmp_path) == ["m.xmf"]
    io.write(tmp_path / "m.xdmf", points, quads, region=region)
    assert listing(tmp_path) == ["m.h5", "m.xdmf", "m.xmf"]


def test_to_meshio(mesh) -> None:
    points, quads, region, _, _ = mesh
    m = io.to_meshio(points, quads, region)
    assert m.points.shape == (len(points), 3)
    np.testing.assert_array_equal(m.cells_dict["quad"], quads)
    np.testing.assert_array_equal(m.cell_data["region"][0], region)


def test_large_mesh_round_trip_is_fast(tmp_path: Path) -> None:
    n = 200
    xs, ys = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    points = np.column_stack([xs.ravel(), ys.ravel()])
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    a = (j * (n + 1) + i).ravel()
    quads = np.column_stack([a, a + 1, a + n + 2, a + n + 1])
    for ext in (".vtu", ".inp"):
        io.write(tmp_path / f"big{ext}", points, quads, region=np.zeros(len(quads), dtype=int))
        _, q, _ = io.read(tmp_path / f"big{ext}")
        np.testing.assert_array_equal(q, quads)


# --- Abaqus ------------------------------------------------------------------------------------


def abaqus_sets(text: str, keyword: str) -> dict[str, list[int]]:
    """Set name -> ids, and check that no data line holds more than 16 ids."""
    sets: dict[str, list[int]] = {}
    current = None
    for line in text.splitlines():
        if line.startswith("*"):
            match = re.match(rf"\*{keyword}, {keyword.lower()}=(\w+)$", line)
            current = match.group(1) if match else None
            if current:
                sets[current] = []
        elif current:
            ids = [int(v) for v in line.split(",")]
            assert len(ids) <= 16
            sets[current].extend(ids)
    return sets


def test_abaqus_structure(tmp_path: Path, mesh) -> None:
    points, quads, region, edges, tags = mesh
    path = io.write(
        tmp_path / "m.inp", points, quads, region=region, boundary_edges=edges, boundary_tag=tags
    )
    text = path.read_text()
    lines = text.splitlines()
    assert lines[0] == "*Heading"
    keywords = [line for line in lines if line.startswith("*")]
    assert "*Node" in keywords and "*Element, type=CPS4R" in keywords

    start = lines.index("*Node") + 1
    nodes = lines[start : start + len(points)]
    assert [int(line.split(",")[0]) for line in nodes] == list(range(1, len(points) + 1))
    assert lines[start + len(points)] == "*Element, type=CPS4R"
    start = lines.index("*Element, type=CPS4R") + 1
    elements = np.array([[int(v) for v in line.split(",")] for line in lines[start:][: len(quads)]])
    np.testing.assert_array_equal(elements[:, 0], np.arange(1, len(quads) + 1))
    np.testing.assert_array_equal(elements[:, 1:], quads + 1)  # 1-based node ids
    assert lines[start + len(quads)].startswith("*")

    elsets = abaqus_sets(text, "Elset")
    assert elsets["REGION_0"] == (np.flatnonzero(region == 0) + 1).tolist()
    assert elsets["REGION_1"] == (np.flatnonzero(region == 1) + 1).tolist()

    nsets = abaqus_sets(text, "Nset")
    assert set(nsets) == {"NS_BOUNDARY", "NS_OUTER", "NS_HOLE", "NS_SHARED"}
    for tag in ("outer", "hole", "shared"):
        expected = np.unique(edges[tags == tag]) + 1
        assert nsets[f"NS_{tag.upper()}"] == expected.tolist()
    assert nsets["NS_BOUNDARY"] == (np.unique(edges) + 1).tolist()
    assert len(nsets["NS_BOUNDARY"]) > 16  # the 16-per-line rule was exercised
    assert len(nsets["NS_OUTER"]) == 14 and len(nsets["NS_HOLE"]) == 4
    assert len(nsets["NS_SHARED"]) == 4


def test_abaqus_default_boundary_set(tmp_path: Path, mesh) -> None:
    points, quads, _, edges, tags = mesh
    path = io.write(tmp_path / "m.inp", points, quads)
    nsets = abaqus_sets(path.read_text(), "Nset")
    free = np.unique(edges[tags != "shared"]) + 1
    assert nsets == {"NS_BOUNDARY": free.tolist()}


def test_abaqus_read_back_and_meshio_agrees(tmp_path: Path, mesh) -> None:
    points, quads, region, edges, tags = mesh
    path = io.write(
        tmp_path / "m.inp", points, quads, region=region, boundary_edges=edges, boundary_tag=tags
    )
    p, q, r = io.read(path)
    assert np.array_equal(p, points)  # repr() floats: bit-exact
    np.testing.assert_array_equal(q, quads)
    np.testing.assert_array_equal(r, region)
    other = meshio.read(path, file_format="abaqus")
    np.testing.assert_allclose(other.points[:, :2], points, rtol=1e-15)
    np.testing.assert_array_equal(other.cells_dict["quad"], quads)


def test_abaqus_reader_general_input(tmp_path: Path) -> None:
    text = """** a hand-written deck
*Heading
two quads
*Node, nset=ALL
10, 0.0, 0.0, 0.0
20, 1.0, 0.0, 0.0
30, 2.0, 0.0, 0.0
40, 0.0, 1.0, 0.0
50, 1.0, 1.0, 0.0
60, 2.0, 1.0, 0.0
*Element, type=S4R, elset=REGION_3
7, 10, 20, 50, 40
*ELEMENT, TYPE=CPE4
8, 20, 30,
   60, 50
*Elset, elset=REGION_1, generate
8, 8, 1
"""
    path = tmp_path / "deck.inp"
    path.write_text(text)
    p, q, r = io.read(path)
    np.testing.assert_array_equal(p, [[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [2, 1]])
    np.testing.assert_array_equal(q, [[0, 1, 4, 3], [1, 2, 5, 4]])
    np.testing.assert_array_equal(r, [3, 1])


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ("*Node\n1, 0, 0\n2, 1, 0\n3, 0, 1\n*Element, type=CPS3\n1, 1, 2, 3\n", "1 CPS3 cells"),
        ("*Node\n1, 0, 0\n*Element, type=CPS4R\n1, 1, 2, 3, 4\n", "undefined node 2"),
        ("*Node\n1, zero, 0\n", "malformed Abaqus data"),
        ("*Include, input=other.inp\n", r"\*Include is not supported"),
        ("*Heading\nnothing\n", "no quad elements"),
    ],
)
def test_abaqus_reader_refuses(tmp_path: Path, body: str, match: str) -> None:
    path = tmp_path / "bad.inp"
    path.write_text(body)
    with pytest.raises(QuadfrontError, match=match):
        io.read(path)


# --- extensions --------------------------------------------------------------------------------


def test_supported_extensions() -> None:
    for ext in (".vtu", ".vtk", ".msh", ".xdmf", ".inp"):
        assert ext in io.SUPPORTED_EXTENSIONS
        assert io.check_extension(f"dir/out{ext.upper()}") == ext


@pytest.mark.parametrize("name", ["out.foo", "out.stl", "out"])
def test_unknown_extension(tmp_path: Path, mesh, name: str) -> None:
    points, quads, *_ = mesh
    with pytest.raises(OptionError, match=r"unknown output extension .* \(supported: \.vtu, "):
        io.check_extension(name)
    with pytest.raises(OptionError, match="unknown output extension"):
        io.write(tmp_path / name, points, quads)
    assert listing(tmp_path) == []


def test_unknown_extension_message() -> None:
    with pytest.raises(OptionError) as info:
        io.check_extension("mesh.foo")
    message = str(info.value)
    assert message.startswith("unknown output extension '.foo' (supported: ")
    assert "\n" not in message


# --- atomic writes -----------------------------------------------------------------------------


def failing_meshio_write(filename, mesh, *args, **kwargs):
    Path(filename).write_text("partial")
    raise RuntimeError("disk on fire")


@pytest.mark.parametrize("ext", [".vtu", ".msh", ".xmf", ".med"])
def test_failed_meshio_write_leaves_nothing(tmp_path: Path, mesh, monkeypatch, ext: str) -> None:
    points, quads, region, _, _ = mesh
    monkeypatch.setattr(meshio, "write", failing_meshio_write)
    with pytest.raises(RuntimeError, match="disk on fire"):
        io.write(tmp_path / f"m{ext}", points, quads, region=region)
    assert listing(tmp_path) == []


def test_failed_write_keeps_previous_file(tmp_path: Path, mesh, monkeypatch) -> None:
    points, quads, region, _, _ = mesh
    path = io.write(tmp_path / "m.vtu", points, quads, region=region)
    before = path.read_bytes()
    monkeypatch.setattr(meshio, "write", failing_meshio_write)
    with pytest.raises(RuntimeError):
        io.write(path, points[::-1].copy(), quads)
    assert path.read_bytes() == before
    assert listing(tmp_path) == ["m.vtu"]


def test_failed_abaqus_write_leaves_nothing(tmp_path: Path, mesh, monkeypatch) -> None:
    points, quads, *_ = mesh

    def broken(*args, **kwargs):
        yield "*Heading\n"
        raise RuntimeError("interrupted")

    monkeypatch.setattr(io, "_abaqus_lines", broken)
    with pytest.raises(RuntimeError, match="interrupted"):
        io.write(tmp_path / "m.inp", points, quads)
    assert listing(tmp_path) == []


def test_meshio_write_error_becomes_quadfront_error(tmp_path: Path, mesh, monkeypatch) -> None:
    points, quads, *_ = mesh

    def refuse(*args, **kwargs):
        raise meshio.WriteError("format says no")

    monkeypatch.setattr(meshio, "write", refuse)
    with pytest.raises(QuadfrontError, match="format says no"):
        io.write(tmp_path / "m.vtk", points, quads)
    assert listing(tmp_path) == []


def test_missing_directory(tmp_path: Path, mesh) -> None:
    points, quads, *_ = mesh
    with pytest.raises(QuadfrontError, match="does not exist"):
        io.write(tmp_path / "nope" / "m.vtu", points, quads)


def test_written_file_mode_follows_umask(tmp_path: Path, mesh) -> None:
    points, quads, *_ = mesh
    umask = os.umask(0o022)
    try:
        path = io.write(tmp_path / "m.inp", points, quads)
    finally:
        os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o644


# --- bad input ---------------------------------------------------------------------------------


def test_write_refuses_bad_arrays(tmp_path: Path, mesh) -> None:
    points, quads, region, _, _ = mesh
    with pytest.raises(QuadfrontError, match=r"points must have shape \(n, 2\)"):
        io.write(tmp_path / "m.vtu", np.zeros((4, 3)), quads)
    with pytest.raises(QuadfrontError, match="quads refer to vertices"):
        io.write(tmp_path / "m.vtu", points[:5], quads)
    with pytest.raises(QuadfrontError, match="region must be integers"):
        io.write(tmp_path / "m.vtu", points, quads, region=region[:-1])
    with pytest.raises(QuadfrontError, match="boundary_tag given without boundary_edges"):
        io.write(tmp_path / "m.inp", points, quads, boundary_tag=np.array(["outer"]))
    assert listing(tmp_path) == []


def test_read_missing_file(tmp_path: Path) -> None:
    with pytest.raises(QuadfrontError, match="no such file"):
        io.read(tmp_path / "missing.vtu")


@pytest.mark.parametrize("name", ["junk.vtu", "junk.msh", "junk.xdmf", "junk.med", "junk.foo"])
def test_read_unreadable_file(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    path.write_bytes(b"\x00\x01 this is not a mesh \xff\n")
    with pytest.raises(QuadfrontError, match="cannot read") as info:
        io.read(path)
    assert "\n" not in str(info.value)


def test_read_refuses_triangles(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    points = rng.random((20, 3))
    points[:, 2] = 0
    triangles = np.array([[i, i + 1, i + 2] for i in range(12)])
    meshio.write(tmp_path / "tri.vtu", meshio.Mesh(points, [("triangle", triangles)]))
    with pytest.raises(
        QuadfrontError, match="^mesh has 12 triangle cells; quadfront handles quads only$"
    ):
        io.read(tmp_path / "tri.vtu")


def test_read_ignores_boundary_lines(tmp_path: Path, mesh) -> None:
    points, quads, region, edges, _ = mesh
    cells = [("line", edges), ("quad", quads)]
    data = {"region": [np.zeros(len(edges), dtype=np.int32), region]}
    meshio.write(tmp_path / "m.vtu", meshio.Mesh(points, cells, cell_data=data))
    _, q, r = io.read(tmp_path / "m.vtu")
    np.testing.assert_array_equal(q, quads)
    np.testing.assert_array_equal(r, region)


def test_read_refuses_non_planar(tmp_path: Path, mesh) -> None:
    points, quads, *_ = mesh
    lifted = np.column_stack([points, points[:, 0]])
    meshio.write(tmp_path / "m.vtu", meshio.Mesh(lifted, [("quad", quads)]))
    with pytest.raises(QuadfrontError, match="is not planar"):
        io.read(tmp_path / "m.vtu")
