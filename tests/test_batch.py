"""Batch meshing: `quadfront mesh "parts/*.geojson" -o OUTDIR/ [--workers N]` (quadfront.batch)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from quadfront import examples
from quadfront.batch import Task, domains_of, is_batch, mesh_task
from quadfront.cli import main
from quadfront.domain import load
from quadfront.io import read
from quadfront.validate import check

PARTS = ("square_hole", "l_shape", "two_regions")


@pytest.fixture
def parts(tmp_path: Path) -> Path:
    d = tmp_path / "parts"
    d.mkdir()
    for name in PARTS:
        (d / f"{name}.geojson").write_text(examples.path(name).read_text())
    bowtie = {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 1], [1, 1], [0, 0]]]}
    (d / "bowtie.geojson").write_text(json.dumps(bowtie))
    return d


def _check_outputs(out: Path, parts: Path) -> None:
    for name in PARTS:
        points, quads, _ = read(out / f"{name}.vtu")
        assert check(points, quads, load(parts / f"{name}.geojson")) == []
    assert not (out / "bowtie.vtu").exists()


@pytest.mark.parametrize("workers", [1, 2])
def test_a_batch_meshes_every_domain_and_reports_the_broken_one(
        parts: Path, tmp_path: Path, workers: int, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    code = main(["mesh", str(parts / "*.geojson"), "-o", f"{out}/", "--workers", str(workers),
                 "--plot", str(tmp_path / "png")])
    lines = capsys.readouterr().out.splitlines()
    assert code == 1  # one domain failed; the others were meshed all the same
    assert len(lines) == len(PARTS) + 2
    assert any("bowtie.geojson: FAILED: DomainError" in line for line in lines)
    assert lines[-1].startswith(f"{len(PARTS)} of {len(PARTS) + 1} domains meshed")
    _check_outputs(out, parts)
    assert sorted(p.stem for p in (tmp_path / "png").iterdir()) == sorted(PARTS)


def test_a_directory_is_a_batch_and_format_chooses_the_files(
        parts: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (parts / "bowtie.geojson").unlink()
    out = tmp_path / "inp"
    assert main(["mesh", str(parts), "-o", str(out) + "/", "--format", "inp"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{n}.inp" for n in PARTS)
    assert "3 of 3 domains meshed" in capsys.readouterr().out


def test_batch_detection_and_errors(parts: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert is_batch("parts/*.geojson", None)
    assert is_batch(str(parts), None)
    assert not is_batch(str(parts / "l_shape.geojson"), "mesh.vtu")
    assert not is_batch('{"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [0, 1]]]}', None)
    with pytest.raises(Exception, match="no domain files match"):
        domains_of(str(parts / "*.nothing"))
    # a bad --workers is refused with one line (one domain with --workers N: test_parallel)
    assert main(["mesh", str(parts / "l_shape.geojson"), "--workers", "0"]) == 2
    assert "workers" in capsys.readouterr().err


def test_a_task_never_raises() -> None:
    rec = mesh_task(Task("no/such/file.geojson", None, None, {"size": 0.1}))
    assert rec["status"] == "failed" and "DomainError" in rec["error"]
    rec = mesh_task(Task(str(examples.path("l_shape")), None, None, {"size": -1.0}))
    assert rec["status"] == "failed" and "Error" in rec["error"]
