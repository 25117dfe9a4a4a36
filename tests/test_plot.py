"""Figures: PNG output, quality and region colouring, extraordinary points, zoom, speed."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PathCollection, PolyCollection
from matplotlib.figure import Figure

from quadfront import plot
from quadfront.errors import OptionError, QuadfrontError
from quadfront.quality import per_quad_scaled_jacobian

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def grid(n: int, jitter: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid of CCW quads on the unit square, interior vertices jittered."""
    xs, ys = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    points = np.column_stack([xs.ravel(), ys.ravel()])
    interior = (points > 0).all(axis=1) & (points < 1).all(axis=1)
    rng = np.random.default_rng(seed)
    points[interior] += rng.uniform(-jitter, jitter, (interior.sum(), 2)) / n
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    a = (j * (n + 1) + i).ravel()
    return points, np.column_stack([a, a + 1, a + n + 2, a + n + 1])


def triangle_of_quads() -> tuple[np.ndarray, np.ndarray]:
    """A triangle split into three quads: the centroid (vertex 6) is interior with valence 3."""
    a, b, c = np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([0.5, 0.9])
    points = np.array([a, b, c, (a + b) / 2, (b + c) / 2, (c + a) / 2, (a + b + c) / 3])
    quads = np.array([[0, 3, 6, 5], [3, 1, 4, 6], [6, 4, 2, 5]])
    return points, quads


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def new_axes():
    return Figure().add_subplot()


# --- PNG ---------------------------------------------------------------------------------------


def test_save_png_writes_valid_png(tmp_path: Path) -> None:
    points, quads = grid(12, jitter=0.2)
    out = plot.save_png(tmp_path / "mesh.png", points, quads, title="grid")
    assert out == tmp_path / "mesh.png"
    assert out.read_bytes()[-12:-4] == b"\x00\x00\x00\x00IEND"
    assert out.stat().st_size > 10_000
    width, height = png_size(out)
    assert 800 <= width <= 2000 and 800 <= height <= 2000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mesh.png"]


def test_save_png_follows_aspect_and_dpi(tmp_path: Path) -> None:
    points, quads = grid(4)
    points = points * [3.0, 1.0]
    width, height = png_size(plot.save_png(tmp_path / "wide.png", points, quads, dpi=50))
    assert width == 400 and height < width / 2


def test_save_png_with_quality_colouring(tmp_path: Path) -> None:
    points, quads = grid(20, jitter=0.3)
    out = plot.save_png(tmp_path / "q.png", points, quads, color="quality")
    assert png_size(out)[0] > 800 and out.stat().st_size > 10_000


def test_failed_save_leaves_no_file(tmp_path: Path, monkeypatch) -> None:
    points, quads = grid(3)

    def broken(self, fname, **kwargs):
        Path(fname).write_bytes(b"partial")
        raise RuntimeError("renderer crashed")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(RuntimeError, match="renderer crashed"):
        plot.save_png(tmp_path / "mesh.png", points, quads)
    assert list(tmp_path.iterdir()) == []


def test_save_png_missing_directory(tmp_path: Path) -> None:
    points, quads = grid(2)
    with pytest.raises(QuadfrontError, match="does not exist"):
        plot.save_png(tmp_path / "nope" / "mesh.png", points, quads)


# --- colouring ---------------------------------------------------------------------------------


def test_quality_colouring_uses_scaled_jacobian() -> None:
    points, quads = grid(8, jitter=0.3)
    ax = plot.plot(points, quads, ax=new_axes(), color="quality")
    faces = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(faces) == 1
    np.testing.assert_allclose(faces[0].get_array(), per_quad_scaled_jacobian(points, quads))
    assert len(ax.figure.axes) == 2  # the colour bar
    assert faces[0].get_clim() == (0.0, 1.0)


def test_region_colouring() -> None:
    points, quads = grid(4)
    region = (np.arange(len(quads)) % 4 < 2).astype(int)
    ax = plot.plot(points, quads, ax=new_axes(), color="region", region=region)
    faces = next(c for c in ax.collections if isinstance(c, PolyCollection))
    colours = faces.get_facecolor()
    assert len(colours) == len(quads)
    assert len({tuple(c) for c in colours}) == 2
    assert len(ax.figure.axes) == 1


def test_bad_colour_options() -> None:
    points, quads = grid(2)
    with pytest.raises(OptionError, match="unknown color 'rainbow'"):
        plot.plot(points, quads, ax=new_axes(), color="rainbow")
    with pytest.raises(OptionError, match="needs region ids"):
        plot.plot(points, quads, ax=new_axes(), color="region")
    with pytest.raises(QuadfrontError, match="region has 3 ids for 4 quads"):
        plot.plot(points, quads, ax=new_axes(), color="region", region=[0, 1, 2])


# --- extraordinary points ----------------------------------------------------------------------


def test_extraordinary_points_by_valence() -> None:
    points, quads = triangle_of_quads()
    np.testing.assert_array_equal(np.flatnonzero(plot.extraordinary_points(points, quads)), [6])
    points, quads = grid(5)
    assert not plot.extraordinary_points(points, quads).any()


def ep_offsets(ax) -> np.ndarray:
    dots = [c for c in ax.collections if isinstance(c, PathCollection)]
    return np.vstack([d.get_offsets() for d in dots]) if dots else np.zeros((0, 2))


def test_plot_marks_extraordinary_points() -> None:
    points, quads = triangle_of_quads()
    ax = plot.plot(points, quads, ax=new_axes())
    np.testing.assert_allclose(ep_offsets(ax), points[[6]])

    mask = np.zeros(len(points), dtype=bool)
    mask[[0, 2]] = True
    ax = plot.plot(points, quads, ax=new_axes(), ep_mask=mask)
    np.testing.assert_allclose(ep_offsets(ax), points[[0, 2]])

    with pytest.raises(QuadfrontError, match="ep_mask has 2 entries for 7 points"):
        plot.plot(points, quads, ax=new_axes(), ep_mask=[True, False])


def test_regular_grid_has_no_dots() -> None:
    points, quads = grid(6)
    ax = plot.plot(points, quads, ax=new_axes())
    assert len(ep_offsets(ax)) == 0
    assert len(ax.lines) == 1  # every edge in one path


# --- layout ------------------------------------------------------------------------------------


def test_zoom_and_aspect() -> None:
    points, quads = grid(10)
    ax = plot.plot(points, quads, ax=new_axes(), zoom=(0.2, 0.3, 0.5, 0.4), title="detail")
    assert ax.get_xlim() == (0.2, 0.5) and ax.get_ylim() == (0.3, 0.4)
    assert ax.get_aspect() == 1.0
    assert ax.get_title() == "detail"
    line = ax.lines[0].get_xydata()
    assert np.nanmax(line[:, 0]) < 0.7  # quads far outside the window were culled


def test_default_limits_cover_the_mesh() -> None:
    points, quads = grid(3)
    ax = plot.plot(points * 2.0 + 5.0, quads, ax=new_axes())  # the mesh spans [5, 7]^2
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 < 5.0 and x1 > 7.0 and y0 < 5.0 and y1 > 7.0


def test_plot_without_axes_uses_pyplot() -> None:
    import matplotlib.pyplot as plt

    points, quads = grid(3)
    try:
        ax = plot.plot(points, quads)
        assert ax is plt.gca()
    finally:
        plt.close("all")


# --- speed -------------------------------------------------------------------------------------


@pytest.mark.parametrize("color", [None, "quality"])
def test_grid_100x100(tmp_path: Path, color: str | None) -> None:
    """(its speed: `quadfront bench micro --only plot_10k`)"""
    points, quads = grid(100, jitter=0.2)
    plot.save_png(tmp_path / "big.png", points, quads, color=color)
    assert (tmp_path / "big.png").stat().st_size > 50_000
