"""The README's Quickstart and Python example run as written (without pip installing anything)."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from quadfront.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def section(title: str) -> str:
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", README, re.MULTILINE | re.DOTALL)
    assert match, f"README has no '## {title}' section"
    return match.group(1)


def code_blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", text, re.MULTILINE | re.DOTALL)


def quickstart() -> list[str]:
    blocks = code_blocks(section("Quickstart"), "sh")
    assert len(blocks) == 1
    return [line.strip() for line in blocks[0].splitlines() if line.strip()]


def test_quickstart_is_exactly_two_commands() -> None:
    install_and_mesh, install_and_test = quickstart()
    assert install_and_mesh.startswith("pip install . && quadfront mesh ")
    assert install_and_test == 'pip install ".[test]" && pytest -q'


def test_ci_runs_the_readme_test_command() -> None:
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    install, test = (part.strip() for part in quickstart()[1].split("&&"))
    assert re.search(rf"^{re.escape(install)}$", ci, re.MULTILINE)
    assert re.search(rf"^{re.escape(test)}$", ci, re.MULTILINE)
    assert "set -euo pipefail" in ci


def test_quickstart_mesh_command_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    command = quickstart()[0].split("&&")[1]
    argv = shlex.split(command)
    assert argv[0] == "quadfront"
    # Inputs are paths in the clone; outputs land in the working directory (here tmp_path).
    args = [str(ROOT / a) if (ROOT / a).is_file() else a for a in argv[1:]]
    monkeypatch.chdir(tmp_path)
    assert main(args) == 0
    out, err = capsys.readouterr()
    assert err == ""
    assert "quads" in out
    written = [a for a in argv[1:] if Path(a).suffix in (".vtu", ".png")]
    assert written
    for name in written:
        assert (tmp_path / name).stat().st_size > 0


def test_python_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = code_blocks(README, "python")
    assert blocks
    monkeypatch.chdir(tmp_path)
    for i, block in enumerate(blocks):
        code = compile(block, f"README.md python block {i}", "exec")
        exec(code, {"__name__": "__readme__"})  # noqa: S102 (our own README, run as a test)
    assert (tmp_path / "plate.vtu").is_file() and (tmp_path / "plate.png").is_file()
