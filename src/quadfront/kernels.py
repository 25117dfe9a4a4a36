"""The numba kernels' first compilation: a notice while it runs, and compiling ahead.

numba compiles a kernel the first time it is called and caches the machine code on disk
(``cache=True``); later processes load it in well under a second. The first run after
installing therefore spends about 40 s of LLVM time (2 cores) before the first quad. So that a
user is not left staring at a silent terminal, ``compile_notice()`` registers a listener on
numba's ``numba:compile`` event, which fires only on a cache miss: at the first one it prints
one line on stderr once compiling has taken a second, and on a terminal keeps it updated with the kernels compiled and the time
taken (``QUADFRONT_NOTICE=0`` silences it; the tests do). ``warmup()`` (``quadfront warmup``) compiles everything ahead: it meshes a small domain
with every registered policy, the clean-up and boundary layers on, and the quality report.
"""
from __future__ import annotations

import os
import sys
import time
from typing import TextIO

import numpy as np

__all__ = ["compile_notice", "warmup"]

_NOTICE = ("quadfront: compiling the numba kernels, once after installing (about a minute; "
           "`quadfront warmup` does it ahead)")


class _Notice:
    """Listener on ``numba:compile``: one stderr line at the first cache miss."""

    def __init__(self, stream: TextIO | None = None):
        self.stream = stream    # None: sys.stderr at the time of printing
        self.compiled = 0
        self.announced = False
        self.depth = 0          # kernels compiling now (a kernel compiles its callees inside)
        self.since = 0.0        # when the outermost of them started
        self.spent = 0.0        # seconds of compiling before that

    def seconds(self) -> float:
        """Seconds spent compiling so far in this process."""
        now = time.perf_counter()
        return self.spent + (now - self.since if self.depth else 0.0)

    def on_start(self, event) -> None:  # noqa: ARG002 - numba's listener signature
        if self.depth == 0:
            self.since = time.perf_counter()
        self.depth += 1

    def on_end(self, event) -> None:  # noqa: ARG002
        self.compiled += 1
        took = self.seconds()
        self.depth = max(self.depth - 1, 0)
        if self.depth == 0:
            self.spent = took
        if os.environ.get("QUADFRONT_NOTICE") == "0":
            return
        out = self.stream if self.stream is not None else sys.stderr
        tty = bool(getattr(out, "isatty", lambda: False)())
        if not self.announced and took >= ANNOUNCE_AFTER:
            self.announced = True
            print(_NOTICE, end="" if tty else "\n", file=out, flush=True)
        elif self.announced and tty:
            print(f"\r{_NOTICE}: {self.compiled} kernels, {took:.0f} s", end="", file=out,
                  flush=True)

    def finish(self) -> None:
        """End the notice line (after the command's work; nothing if nothing compiled)."""
        out = self.stream if self.stream is not None else sys.stderr
        if self.announced and getattr(out, "isatty", lambda: False)():
            print(file=out, flush=True)
        self.announced = False


_listener: _Notice | None = None
ANNOUNCE_AFTER = 1.0
"""Seconds of compiling before the notice shows (a rarely used kernel compiles quietly)."""


def compile_notice(stream: TextIO | None = None) -> _Notice:
    """Register (once per process) the listener that announces a first compilation on
    ``stream`` (stderr); returns it (``.finish()`` ends its line, ``.compiled`` counts)."""
    global _listener
    if _listener is None:
        from numba.core import event

        _listener = _Notice(stream)

        class _L(event.Listener):
            def on_start(self, ev):
                _listener.on_start(ev)

            def on_end(self, ev):
                _listener.on_end(ev)

        event.register("numba:compile", _L())
    return _listener


def warmup(stream: TextIO | None = None) -> dict[str, float]:
    """Compile (or load) every kernel a ``quadfront mesh`` can call; seconds per stage."""
    from quadfront import POLICIES
    from quadfront.meshing import mesh
    from quadfront.quality import report

    ring = [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (2.0, 3.6), (0.0, 3.0)]
    hole = [(1.0, 1.0), (1.0, 2.0), (2.2, 2.0), (2.2, 1.0)]
    domain = {"type": "Polygon", "coordinates": [ring + ring[:1], hole + hole[:1]]}
    took: dict[str, float] = {}
    for name in POLICIES:
        t0 = time.perf_counter()
        m = mesh(domain, 0.5, policy=name)
        report(m.points, m.quads)
        took[name] = time.perf_counter() - t0
    t0 = time.perf_counter()
    mesh(domain, 0.5, boundary_layers=2, bl_thickness=0.05)
    took["boundary layers"] = time.perf_counter() - t0
    t0 = time.perf_counter()  # a large mesh's closures (engine.local_close) use one more
    from quadfront.engine.local_close import Buffers

    Buffers(m.points, m.quads, np.zeros(len(m.points), np.int64)).window(m.quads[0], 2)
    took["large meshes"] = time.perf_counter() - t0
    if stream is not None:
        for k, v in took.items():
            print(f"warmup: {k}: {v:.1f} s", file=stream)
    return took
