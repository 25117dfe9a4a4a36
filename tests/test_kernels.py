"""The first-compilation notice and `quadfront warmup` (quadfront.kernels)."""
from __future__ import annotations

import io

import numpy as np
import pytest
from numba import njit

from quadfront import kernels
from quadfront.cli import main


def _fresh_kernel():
    @njit(cache=False)
    def twice(x):
        return 2.0 * x

    return twice


def test_a_compile_is_announced_once_past_the_threshold(monkeypatch: pytest.MonkeyPatch) -> None:
    notice = kernels.compile_notice()
    stream = io.StringIO()
    monkeypatch.setattr(notice, "stream", stream)
    monkeypatch.setattr(notice, "announced", False)
    monkeypatch.setattr(kernels, "ANNOUNCE_AFTER", 0.0)
    monkeypatch.setenv("QUADFRONT_NOTICE", "1")
    before = notice.compiled
    assert _fresh_kernel()(np.float64(2.0)) == 4.0  # a real numba compilation
    assert notice.compiled > before
    assert stream.getvalue().count("compiling the numba kernels") == 1
    _fresh_kernel()(np.float64(3.0))  # announced already: no second line
    assert stream.getvalue().count("compiling the numba kernels") == 1
    notice.finish()


def test_a_short_compile_is_quiet(monkeypatch: pytest.MonkeyPatch) -> None:
    notice = kernels.compile_notice()
    stream = io.StringIO()
    monkeypatch.setattr(notice, "stream", stream)
    monkeypatch.setattr(notice, "announced", False)
    monkeypatch.setattr(notice, "spent", 0.0)
    monkeypatch.setattr(kernels, "ANNOUNCE_AFTER", 3600.0)
    monkeypatch.setenv("QUADFRONT_NOTICE", "1")
    _fresh_kernel()(np.float64(2.0))
    assert stream.getvalue() == ""


def test_warmup_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["warmup"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("warmup: ") and "kernels compiled" in out
