"""The command line through ``quadfront.cli.main(argv)``: outputs, JSON, exit codes, bad input."""
from __future__ import annotations

import importlib
import json
import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from quadfront import examples, io, quality
from quadfront.cli import main
from quadfront.errors import QuadfrontError

# The module behind `quadfront.mesh`.
mesh_module = importlib.import_module("quadfront.meshing")

# A polygonal example: the mesh boundary is the domain boundary exactly, so it validates against it.
EXAMPLE = "l_shape"
SIZE = "0.25"
REQUIRED_JSON_KEYS = {"quads", "vertices", "time_s", "policy", "fallbacks", "type_counts"}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def report_keys() -> set[str]:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    return set(quality.report(pts, np.array([[0, 1, 2, 3]]), time_s=0.0))


def assert_one_error_line(err: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    assert "Traceback" not in err


@pytest.fixture(scope="module")
def vtu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli") / f"{EXAMPLE}.vtu"
    assert main(["mesh", EXAMPLE, "--size", SIZE, "-o", str(path)]) == 0
    return path


# --- mesh ------------------------------------------------------------------------------------


@pytest.mark.parametrize("ext", [".vtu", ".inp", ".msh"])
def test_mesh_writes_a_file_that_reads_back(capsys, tmp_path: Path, ext: str) -> None:
    out = tmp_path / f"m{ext}"
    code, stdout, err = run(capsys, "mesh", EXAMPLE, "--size", SIZE, "-o", out, "--json")
    assert code == 0, err
    rep = json.loads(stdout)
    assert out.is_file()
    points, quads, region = io.read(out)
    assert len(quads) == rep["quads"] > 0
    assert len(points) == rep["vertices"]
    assert region is not None and (region == 0).all()
    assert rep["output"] == str(out)


def test_mesh_summary_is_one_line(capsys, tmp_path: Path) -> None:
    out = tmp_path / "m.vtu"
    code, stdout, err = run(capsys, "mesh", EXAMPLE, "--size", SIZE, "-o", out)
    assert code == 0, err
    lines = stdout.strip().splitlines()
    assert len(lines) == 1
    assert "quads" in lines[0] and "vertices" in lines[0] and "scaled Jacobian" in lines[0]
    assert "fallbacks" in lines[0] and str(out) in lines[0]
    assert err == ""


def test_mesh_progress_counts_every_region_and_changes_nothing(capsys, tmp_path: Path) -> None:
    """--progress reports, through the loop's callback, the quads the front made in all
    regions (the last report is their sum: the type counts of the JSON); same mesh without."""
    a, b = tmp_path / "a.vtu", tmp_path / "b.vtu"
    code, out, err = run(capsys, "mesh", "two_regions", "--size", "0.05", "-o", a, "--json",
                         "--progress")
    assert code == 0, err
    reports = re.findall(r"advancing front: (\d+) quads", err)
    assert len(reports) >= 2
    steps = json.loads(out)["type_counts"]
    front_quads = sum(v for k, v in steps.items() if k not in ("split",))
    assert int(reports[-1]) == front_quads
    assert [int(r) for r in reports] == sorted(int(r) for r in reports)
    assert main(["mesh", "two_regions", "--size", "0.05", "-o", str(b)]) == 0
    capsys.readouterr()
    (pa, qa, _), (pb, qb, _) = io.read(a), io.read(b)
    assert np.array_equal(pa, pb) and np.array_equal(qa, qb)


def test_mesh_json_has_the_contract_keys(capsys) -> None:
    code, stdout, err = run(capsys, "mesh", "two_regions", "--json")
    assert code == 0, err
    rep = json.loads(stdout)  # exactly one JSON object, nothing else on stdout
    assert isinstance(rep, dict)
    missing = (REQUIRED_JSON_KEYS | report_keys()) - set(rep)
    assert not missing
    assert rep["policy"] == "rules"  # the default
    assert rep["quads"] > 0 and rep["time_s"] > 0
    assert all(isinstance(v, int) for v in rep["fallbacks"].values())
    assert rep["fallbacks_total"] == sum(rep["fallbacks"].values())
    assert rep["output"] is None and rep["plot"] is None


def test_mesh_without_output_writes_nothing_but_the_plot(capsys, tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "mesh", EXAMPLE, "--size", SIZE, "--plot", "m.png",
                       "--color", "quality")
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.png"]
    assert (tmp_path / "m.png").read_bytes()[:8] == PNG_MAGIC


def test_mesh_accepts_a_file_path_and_inline_wkt(capsys) -> None:
    code, _, err = run(capsys, "mesh", examples.path(EXAMPLE), "--size", SIZE)
    assert code == 0, err
    code, stdout, err = run(capsys, "mesh", "POLYGON ((0 0, 2 0, 2 1, 0 1, 0 0))", "--size",
                            "0.25", "--json")
    assert code == 0, err
    assert json.loads(stdout)["quads"] == 32


def test_mesh_options_reach_the_mesher(capsys) -> None:
    code, stdout, err = run(capsys, "mesh", EXAMPLE, "--size", SIZE,
                            "--no-smooth", "--max-elements", "100000", "--json")
    assert code == 0, err
    assert json.loads(stdout)["size"] == pytest.approx(0.25)


# --- bad input: exit 2, one error line, no output ----------------------------------------------


def _bad_cases() -> list[tuple[str, list[str], str]]:
    """(id, argv with {tmp} for the temporary directory, text the error line must contain)."""
    m = ["mesh", EXAMPLE, "-o", "{tmp}/out.vtu", "--plot", "{tmp}/out.png"]
    return [
        ("negative size", [*m, "--size", "-1"], "size"),
        ("zero size", [*m, "--size", "0"], "size"),
        ("nan size", [*m, "--size", "nan"], "size"),
        ("inf size", [*m, "--size", "inf"], "size"),
        ("-inf size", [*m, "--size=-inf"], "size"),
        ("absurdly small size", [*m, "--size", "1e-12"], "small"),
        ("too many elements", [*m, "--size", "1e-5"], "quads"),
        ("max elements", [*m, "--size", SIZE, "--max-elements", "10"], "quads"),
        ("non-positive max elements", [*m, "--max-elements", "0"], "max_elements"),
        ("size not a number", [*m, "--size", "abc"], "--size"),
        ("unknown policy", [*m, "--policy", "nosuch"], "unknown policy"),
        ("missing domain file", ["mesh", "{tmp}/nosuch.geojson", "-o", "{tmp}/out.vtu"],
         "not found"),
        ("unknown extension", ["mesh", EXAMPLE, "-o", "{tmp}/out.foo"], "extension"),
        ("no extension", ["mesh", EXAMPLE, "-o", "{tmp}/out"], "extension"),
        ("missing directory", ["mesh", EXAMPLE, "-o", "{tmp}/no/out.vtu"], "does not exist"),
        ("plot not png", ["mesh", EXAMPLE, "-o", "{tmp}/out.vtu", "--plot", "{tmp}/out.jpg"],
         ".png"),
        ("color without plot", ["mesh", EXAMPLE, "-o", "{tmp}/out.vtu", "--color", "quality"],
         "--plot"),
        ("unknown color", [*m, "--color", "pink"], "--color"),
        ("self-crossing domain", ["mesh", "{tmp}/bowtie.geojson", "-o", "{tmp}/out.vtu"],
         "crosses itself"),
        ("empty domain file", ["mesh", "{tmp}/empty.geojson", "-o", "{tmp}/out.vtu"],
         "file is empty"),
        ("unknown option", [*m, "--bogus"], "--bogus"),
        ("missing command", [], "missing command"),
        ("unknown command", ["frobnicate"], "frobnicate"),
        ("unknown training stage", ["train", "rlx"], "usage: quadfront train"),
        ("training without a stage", ["train"], "usage: quadfront train"),
        ("quality of a missing file", ["quality", "{tmp}/nosuch.vtu"], "no such file"),
        ("quality of a garbage file", ["quality", "{tmp}/garbage.vtu"], "cannot read"),
        ("plot without -o", ["plot", "{tmp}/garbage.vtu"], "--output"),
        ("plot to a non-png", ["plot", "{tmp}/garbage.vtu", "-o", "{tmp}/out.jpg"], ".png"),
    ]


@pytest.mark.parametrize(("argv", "needle"), [c[1:] for c in _bad_cases()],
                         ids=[c[0] for c in _bad_cases()])
def test_bad_input_is_one_error_line_and_exit_2(capsys, tmp_path: Path, argv: list[str],
                                                 needle: str) -> None:
    (tmp_path / "bowtie.geojson").write_text(json.dumps(
        {"type": "Polygon", "coordinates": [[[0, 0], [1, 1], [1, 0], [0, 1], [0, 0]]]}))
    (tmp_path / "empty.geojson").write_text("")
    (tmp_path / "garbage.vtu").write_text("not a mesh\n")
    before = sorted(tmp_path.iterdir())
    code, out, err = run(capsys, *(a.replace("{tmp}", str(tmp_path)) for a in argv))
    assert code == 2
    assert out == ""
    assert_one_error_line(err)
    assert needle in err
    assert sorted(tmp_path.iterdir()) == before  # no output file, not even a temporary one


def test_internal_error_is_exit_3_without_traceback(capsys, monkeypatch: pytest.MonkeyPatch,
                                                    tmp_path: Path) -> None:
    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(mesh_module, "mesh", broken)
    monkeypatch.delenv("QUADFRONT_DEBUG", raising=False)
    code, out, err = run(capsys, "mesh", EXAMPLE, "-o", tmp_path / "out.vtu")
    assert code == 3
    assert out == ""
    assert_one_error_line(err)
    assert err.startswith("error: internal error: RuntimeError: boom")
    assert not any(tmp_path.iterdir())

    monkeypatch.setenv("QUADFRONT_DEBUG", "1")
    code, _, err = run(capsys, "mesh", EXAMPLE)
    assert code == 3
    assert "Traceback" in err and "boom" in err


def test_a_missing_optional_dependency_is_exit_2(capsys, monkeypatch: pytest.MonkeyPatch,
                                                  tmp_path: Path) -> None:
    def needs_h5py(self, path):
        raise ModuleNotFoundError("No module named 'h5py'", name="h5py")

    monkeypatch.setattr(mesh_module.Mesh, "write", needs_h5py)
    code, out, err = run(capsys, "mesh", EXAMPLE, "--size", SIZE, "-o", tmp_path / "m.xdmf")
    assert code == 2 and out == ""
    assert_one_error_line(err)
    assert "pip install h5py" in err


def test_a_failed_second_write_removes_the_first(capsys, monkeypatch: pytest.MonkeyPatch,
                                                 tmp_path: Path) -> None:
    def failing_png(self, path, **kwargs):
        raise QuadfrontError(f"cannot write '{path}': disk full")

    monkeypatch.setattr(mesh_module.Mesh, "save_png", failing_png)
    for out in ("out.vtu", "out.xdmf"):  # .xdmf: its .h5 goes too
        code, _, err = run(capsys, "mesh", EXAMPLE, "--size", SIZE, "-o", tmp_path / out,
                           "--plot", tmp_path / "out.png")
        assert code == 2
        assert_one_error_line(err)
        assert not any(tmp_path.iterdir())


def test_xdmf_output_names_both_files(capsys, tmp_path: Path) -> None:
    code, out, _ = run(capsys, "mesh", EXAMPLE, "--size", SIZE, "-o", tmp_path / "m.xdmf")
    assert code == 0
    assert out.rstrip().endswith(f"wrote {tmp_path / 'm.xdmf'}, {tmp_path / 'm.h5'}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.h5", "m.xdmf"]


# --- quality, plot, examples, bench, help ------------------------------------------------------


def test_quality_says_valid_for_a_mesh_we_made(capsys, vtu: Path) -> None:
    code, out, err = run(capsys, "quality", vtu, "--domain", EXAMPLE)
    assert code == 0, err
    lines = out.strip().splitlines()
    assert lines[-1] == "VALID"
    assert "quads" in lines[0]


def test_quality_json(capsys, vtu: Path) -> None:
    code, out, err = run(capsys, "quality", vtu, "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert report_keys() - {"time_s"} <= set(rep)
    assert "valid" not in rep

    code, out, err = run(capsys, "quality", vtu, "--domain", examples.path(EXAMPLE), "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert rep["valid"] is True and rep["reasons"] == []


def test_quality_against_another_domain_is_invalid_with_exit_1(capsys, vtu: Path,
                                                               tmp_path: Path) -> None:
    square = tmp_path / "square.wkt"
    square.write_text("POLYGON ((0 0, 3 0, 3 3, 0 3, 0 0))")
    code, out, err = run(capsys, "quality", vtu, "--domain", square)
    assert code == 1
    assert re.search(r"^INVALID \(\d+ problems\):$", out, re.MULTILINE), out
    assert err == ""


def test_quality_of_two_regions_read_back(capsys, tmp_path: Path) -> None:
    out = tmp_path / "two.inp"
    assert run(capsys, "mesh", "two_regions", "-o", out)[0] == 0
    code, stdout, err = run(capsys, "quality", out, "--domain", "two_regions")
    assert code == 0, err
    assert stdout.strip().splitlines()[-1] == "VALID"


def test_plot_writes_a_png(capsys, vtu: Path, tmp_path: Path) -> None:
    png = tmp_path / "m.png"
    code, out, err = run(capsys, "plot", vtu, "-o", png, "--color", "quality")
    assert code == 0, err
    assert png.read_bytes()[:8] == PNG_MAGIC
    assert str(png) in out
    code, _, err = run(capsys, "plot", vtu, "-o", tmp_path / "r.png", "--color", "region")
    assert code == 0, err


def test_examples_lists_the_names(capsys) -> None:
    code, out, _ = run(capsys, "examples")
    assert code == 0
    assert out.split() == examples.names()
    assert "gear" in out.split()


def test_bench_forwards_its_arguments(capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[list[str]] = []
    fake = types.ModuleType("quadfront.bench.commands")
    fake.main = lambda argv: seen.append(list(argv)) or 0
    monkeypatch.setitem(sys.modules, "quadfront.bench.commands", fake)
    assert main(["bench", "quality", "--json", "--size", "0.1"]) == 0
    assert seen == [["quality", "--json", "--size", "0.1"]]

    fake.main = lambda argv: 4
    assert main(["bench", "speed"]) == 4


@pytest.mark.parametrize("argv", [["--help"], ["mesh", "--help"], ["quality", "--help"],
                                  ["--version"]])
def test_help_and_version_exit_0(capsys, argv: list[str]) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 0
    assert "quadfront" in out
    assert err == ""


def test_quality_accepts_the_mesh_of_a_noisy_traced_outline(tmp_path, capsys):
    """A 100-vertex circle with 3 % radial noise: the vertices that turn the boundary by less
    than 30 degrees are not seeds, so boundary edges are chords over small zigzags whose
    midpoints sit up to ~0.2 edge lengths off the trace; `quality --domain` reported the mesh
    quadfront had just made (and validated) invalid."""
    import math

    rng = np.random.default_rng(3)
    t = np.linspace(0, 2 * math.pi, 100, endpoint=False)
    r = 1 + 0.03 * rng.standard_normal(100)
    xy = np.c_[r * np.cos(t), r * np.sin(t)]
    src = tmp_path / "noisy.geojson"
    src.write_text(json.dumps({"type": "Polygon",
                               "coordinates": [np.vstack([xy, xy[:1]]).tolist()]}))
    out = tmp_path / "noisy.vtu"
    assert main(["mesh", str(src), "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["quality", str(out), "--domain", str(src)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "VALID"
