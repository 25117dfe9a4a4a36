"""The README and docs/*.md say what is true: the Quickstart and Python example run as written
(without pip installing anything), every command they name exists with the options they give,
their links resolve, the README's headline figures are the ones docs/ records, and no page
tells history."""
from __future__ import annotations

import importlib.util
import json
import re
import shlex
from pathlib import Path

import pytest

import quadfront
from quadfront.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
DOCS = {p.name: p.read_text(encoding="utf-8") for p in sorted((ROOT / "docs").glob("*.md"))}
PAGES = {"README.md": README, **{f"docs/{name}": text for name, text in DOCS.items()}}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def section(title: str, text: str = README) -> str:
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", text, re.MULTILINE | re.DOTALL)
    assert match, f"no '## {title}' section"
    return match.group(1)


def code_blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", text, re.MULTILINE | re.DOTALL)


def quickstart() -> list[str]:
    blocks = code_blocks(section("Quickstart"), "sh")
    assert len(blocks) == 1
    return [line.strip() for line in blocks[0].splitlines() if line.strip()]


# --- the README is for users ------------------------------------------------------------------


def test_readme_is_short() -> None:
    assert len(README.splitlines()) <= 250


def test_readme_has_the_user_sections() -> None:
    for title in ("Quickstart", "Usage", "Formats", "The quality report", "The guard",
                  "Headline figures"):
        section(title)


@pytest.mark.parametrize("page", sorted(PAGES))
def test_no_page_tells_history(page: str) -> None:
    """What is true now, not how it came to be: no "used to", no commit hashes, no before/after."""
    text = PAGES[page]
    for pattern in (r"\bused to\b", r"\bno longer\b", r"\bbefore the (change|fix)\b",
                    r"\bprevious (commit|engine|measurement|version)", r"\bcommit [0-9a-f]{7,}\b",
                    r"\b(until|since) (the|commit)\b.*\bchange", r"\bthe old (rule|engine)\b"):
        found = re.search(pattern, text, re.IGNORECASE)
        assert found is None, f"{page}: {found.group(0)!r}"


# --- the Quickstart ---------------------------------------------------------------------------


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
    inputs = [a for a in argv[1:] if (ROOT / a).is_file()]
    assert len(inputs) == 1, "the Quickstart meshes one shipped example file"
    args = [str(ROOT / a) if a in inputs else a for a in argv[1:]]
    monkeypatch.chdir(tmp_path)
    assert main(args) == 0
    out, err = capsys.readouterr()
    assert err == ""
    # the one summary line the README describes
    lines = out.strip().splitlines()
    assert len(lines) == 1
    assert re.match(r"^\d+ quads, \d+ vertices, [\d.]+ s; scaled Jacobian worst 0\.\d+ mean "
                    r"0\.\d+; EP [\d.]+%; \d+ guard fallbacks", lines[0]), lines[0]
    mesh_file = tmp_path / argv[argv.index("-o") + 1]
    png_file = tmp_path / argv[argv.index("--plot") + 1]
    assert mesh_file.suffix == ".vtu" and png_file.suffix == ".png"
    assert png_file.read_bytes()[:8] == PNG_MAGIC
    # the mesh file it writes reads back and is valid against the input domain
    assert main(["quality", str(mesh_file), "--domain", str(ROOT / inputs[0])]) == 0
    assert "VALID" in capsys.readouterr().out.splitlines()


def test_python_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocks = code_blocks(README, "python")
    assert blocks
    monkeypatch.chdir(tmp_path)
    for i, block in enumerate(blocks):
        code = compile(block, f"README.md python block {i}", "exec")
        exec(code, {"__name__": "__readme__"})  # noqa: S102 (our own README, run as a test)
    assert (tmp_path / "plate.vtu").is_file()
    assert (tmp_path / "plate.png").read_bytes()[:8] == PNG_MAGIC


# --- what the README says the outputs hold ----------------------------------------------------


def test_json_and_quality_report_hold_the_documented_fields(
        capsys: pytest.CaptureFixture[str]) -> None:
    table = section("The quality report")
    documented = set()
    for row in re.findall(r"^\| (`.*?) \|", table, re.MULTILINE):
        documented |= set(re.findall(r"`(\w+)`", row))
    m = quadfront.mesh(quadfront.examples.path("square_hole"))
    report = m.quality()
    # quality_report on plain arrays gives the same fields, less the meshing time
    assert set(quadfront.quality_report(m.points, m.quads)) == set(report) - {"time_s"}
    assert documented == set(report), documented ^ set(report)
    usage = section("Usage")
    json_bullet = next(b for b in usage.split("\n- ") if b.startswith("`mesh` prints one line"))
    keys = set(re.findall(r"`(\w+)`", json_bullet.split("--json")[1]))
    assert main(["mesh", "square_hole", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"quads", "vertices", "time_s", "fallbacks"} <= keys
    assert keys <= set(out), keys - set(out)
    assert set(report) <= set(out)


def test_fallback_kinds_named_in_the_docs_exist() -> None:
    """Every counter docs/method.md lists for the guard is a name the package counts."""
    guard = section("The guard and its fallbacks", DOCS["method.md"])
    names = set(re.findall(r"`([a-z]+(?:_[a-z]+)+)`", guard)) - {"m", "quadfront"}
    assert {"next_proposal", "front_split", "step_bound", "whole_mesh_by_rules"} <= names
    src = "\n".join(p.read_text(encoding="utf-8") for p in (ROOT / "src").rglob("*.py"))
    for name in names:
        assert re.search(rf"[\"']{name}[\"']", src), f"{name} is counted nowhere in src/"


# --- every command and link in README and docs/ -----------------------------------------------


def _spans(text: str) -> list[str]:
    """Command lines: inline code spans, and the lines of code blocks (4-space or fenced)."""
    out = [" ".join(s.split()) for s in re.findall(r"(?<!`)`([^`]+)`(?!`)", text)]
    for block in re.findall(r"^```\w*\n(.*?)^```", text, re.MULTILINE | re.DOTALL):
        out += block.splitlines()
    # a synopsis continues on lines that start with "[": join them to the line before
    joined: list[str] = []
    for line in re.findall(r"^( {4}.*)$", text, re.MULTILINE):
        if line.strip().startswith("[") and joined:
            joined[-1] += " " + line.strip()
        else:
            joined.append(line.strip())
    return out + joined


def _commands(prog: str) -> list[tuple[str, str]]:
    found = []
    for page, text in PAGES.items():
        for span in _spans(text):
            for part in span.split("&&"):
                part = part.split("#")[0].strip()
                if part.startswith(prog + " "):
                    found.append((page, part))
    return found


def _help(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    code = main([*argv, "--help"])
    out = capsys.readouterr().out
    assert code == 0, f"quadfront {' '.join(argv)} --help exits {code}"
    return out


def test_every_quadfront_command_in_the_docs_exists(capsys: pytest.CaptureFixture[str]) -> None:
    commands = _commands("quadfront")
    assert len(commands) > 30
    top = _help([], capsys)
    checked = set()
    for page, command in commands:
        words = command.split()[1:]
        sub = words[0]
        assert sub in top, f"{page}: {command}: no subcommand {sub!r}"
        subsubs = [None]
        if sub in ("bench", "train"):
            if len(words) < 2 or words[1].startswith("-") or words[1] in ("SUITE", "..."):
                continue
            subsubs = words[1].split("|")
        for subsub in subsubs:
            argv = [sub] if subsub is None else [sub, subsub]
            if sub == "train" and subsub in ("sl", "rl") and importlib.util.find_spec("torch") is None:
                continue  # needs .[learn]; checked where torch is installed
            checked.add(tuple(argv))
            text = _help(argv, capsys)
            for choices in re.findall(r"--policy ((?:\w+\|)+\w+)", command):
                for policy in choices.split("|"):
                    assert re.search(rf"\b{policy}\b", text), f"{page}: {command}: no policy {policy}"
            for option in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", " ".join(words[1:])):
                assert re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", text), (
                    f"{page}: {command}: quadfront {' '.join(argv)} has no option {option}")
    assert ("mesh",) in checked and ("bench", "paper") in checked


def test_every_script_named_in_the_docs_exists() -> None:
    commands = _commands("python")
    assert commands
    for page, command in commands:
        argv = shlex.split(command)
        script = ROOT / argv[1]
        assert argv[1].startswith(("experiments/", "examples/")), (
            f"{page}: {command}: scripts live in experiments/ (research) or examples/ (usage)")
        assert script.is_file(), f"{page}: {command}: no {argv[1]}"
        source = script.read_text(encoding="utf-8")
        for option in (a for a in argv[2:] if a.startswith("--")):
            assert f'"{option}"' in source, f"{page}: {command}: {argv[1]} has no {option}"


@pytest.mark.parametrize("page", sorted(PAGES))
def test_links_and_images_resolve(page: str) -> None:
    base = (ROOT / page).parent
    targets = re.findall(r"\]\(([^)#\s]+)(?:#([\w-]+))?\)", PAGES[page])
    for target, anchor in targets:
        if target.startswith("http"):
            continue
        path = (base / target).resolve()
        assert path.exists(), f"{page}: link to missing {target}"
        if path.suffix == ".png":
            assert path.read_bytes()[:8] == PNG_MAGIC
        if anchor:
            text = path.read_text(encoding="utf-8")
            slugs = {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
                     for h in re.findall(r"^#+ (.*)$", text, re.MULTILINE)}
            assert anchor in slugs, f"{page}: no section #{anchor} in {target}"


def test_readme_lists_every_docs_page() -> None:
    docs = section("Documentation")
    for name in DOCS:
        assert f"docs/{name}" in docs, f"README does not list docs/{name}"


def test_headline_figures_are_the_ones_docs_record() -> None:
    """Each figure the README quotes (a percentage, a ratio, a score) is written in docs/ too, so
    the two cannot drift apart."""
    figures = re.findall(r"(?<![\w.])(\d+\.\d+(?: %|x)?|\d+/\d+)", section("Headline figures"))
    assert len(figures) > 15
    docs = "\n".join(DOCS.values())
    for figure in figures:
        assert figure in docs, f"README figure {figure} is in no docs/ page"
