"""In a notebook: a Mesh shows itself (PNG, SVG, HTML with its quality table); long loops show
progress bars on stderr when it is a terminal or when asked, and nothing otherwise."""
from __future__ import annotations

import base64
import re
import sys
import xml.etree.ElementTree as ET

import pytest

import quadfront
import quadfront.meshing
from quadfront import progress
from quadfront.bench.commands import main as bench_main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def gear() -> quadfront.Mesh:
    m = quadfront.mesh(quadfront.examples.path("gear"))
    assert m.validate() == []
    return m


def test_png_repr(gear) -> None:
    png = gear._repr_png_()
    assert png[:8] == PNG_MAGIC and len(png) > 10_000


def test_svg_repr_parses_and_draws_every_quad(gear) -> None:
    root = ET.fromstring(gear._repr_svg_())
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    text = "".join(root.itertext())
    assert f"{len(gear.quads)} quads" in text  # the quality summary is the title
    assert "scaled Jacobian" in text
    faces = root.findall(".//{http://www.w3.org/2000/svg}g[@id='PolyCollection_1']/"
                         "{http://www.w3.org/2000/svg}path")
    assert len(faces) == len(gear.quads)


def test_big_mesh_has_no_svg(gear, monkeypatch) -> None:
    monkeypatch.setattr(quadfront.meshing, "SVG_MAX_QUADS", len(gear.quads) - 1)
    assert gear._repr_svg_() is None


def test_html_and_mimebundle(gear) -> None:
    bundle = gear._repr_mimebundle_()
    assert set(bundle) == {"text/plain", "image/png", "text/html"}
    assert bundle["image/png"][:8] == PNG_MAGIC
    html = bundle["text/html"]
    embedded = re.search(r"data:image/png;base64,([A-Za-z0-9+/=]+)", html).group(1)
    assert base64.b64decode(embedded)[:8] == PNG_MAGIC
    rep = gear.quality()
    assert f"<td>{rep['quads']}</td>" in html
    assert f"{rep['sj_worst']:.3f} / {rep['sj_mean']:.3f}" in html
    assert bundle["text/plain"] == repr(gear)
    assert repr(gear) == (f"<quadfront.Mesh: {len(gear.quads)} quads, {len(gear.points)} "
                          "vertices, 1 region, policy rules>")


# --- progress ----------------------------------------------------------------------------------


def test_enabled_follows_the_terminal_the_environment_and_the_caller(monkeypatch) -> None:
    pytest.importorskip("tqdm")
    monkeypatch.delenv(progress.ENV, raising=False)
    monkeypatch.setattr(sys, "stderr", _Stream(tty=False))
    assert not progress.enabled()
    monkeypatch.setattr(sys, "stderr", _Stream(tty=True))
    assert progress.enabled()
    assert not progress.enabled(False)
    monkeypatch.setenv(progress.ENV, "0")
    assert not progress.enabled()
    assert progress.enabled(True)
    monkeypatch.setattr(sys, "stderr", _Stream(tty=False))
    monkeypatch.setenv(progress.ENV, "1")
    assert progress.enabled()


def test_without_tqdm_bars_are_silent(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "tqdm", None)
    assert not progress.enabled(True)
    bar = progress.bar(range(3), desc="x", asked=True)
    assert list(bar) == [0, 1, 2]
    with progress.bar(total=3, asked=True) as b:
        b.update()
        b.set_postfix_str("y")
    ticker = progress.Ticker(2, "t", asked=True)
    ticker("a")
    ticker.close()
    assert capsys.readouterr().err == "  [1/2] a\n"  # no bar, so the line a log keeps


def test_ticker_bar_lines_or_nothing(monkeypatch, capsys) -> None:
    pytest.importorskip("tqdm")
    monkeypatch.delenv(progress.ENV, raising=False)
    for asked, lines in ((True, True), (None, True), (False, True), (None, False)):
        ticker = progress.Ticker(3, "work", unit="mesh", asked=asked, lines=lines)
        for name in "abc":
            ticker(name)
        ticker.close()
        err = capsys.readouterr().err
        if asked:
            assert "work" in err and "3/3" in err and "[1/3]" not in err
        elif asked is None and lines:  # stderr is captured: not a terminal
            assert err == "  [1/3] a\n  [2/3] b\n  [3/3] c\n"
        else:
            assert err == ""


def test_bench_quality_progress_bar(capsys) -> None:
    pytest.importorskip("tqdm")
    pytest.importorskip("gmsh")
    assert bench_main(["quality", "--only", "l_shape,t_shape", "--jobs", "0",
                       "--progress"]) == 0
    err = capsys.readouterr().err
    assert "heldout (rules)" in err and "2/2" in err and "t_shape" in err


class _Stream:
    """A stand-in stderr that says whether it is a terminal."""

    def __init__(self, tty: bool) -> None:
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        return None
