"""Progress bars for long loops (benchmarks, training, batches): tqdm on stderr when stderr is a
terminal or when asked, silent otherwise.

tqdm is optional: without it every bar is the silent stand-in. ``QUADFRONT_PROGRESS=1`` asks for
bars (e.g. in a log file), ``QUADFRONT_PROGRESS=0`` silences them; a caller's explicit ``asked``
(a ``--progress`` or ``--quiet`` flag) wins over both.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import Any

__all__ = ["ENV", "Ticker", "bar", "enabled"]

ENV = "QUADFRONT_PROGRESS"


def enabled(asked: bool | None = None) -> bool:
    """Whether a bar shows: ``asked`` if given, else ``QUADFRONT_PROGRESS``, else stderr is a
    terminal; and in every case only when tqdm can be imported."""
    if asked is None:
        env = os.environ.get(ENV)
        if env is not None and env.strip():
            asked = env.strip().lower() not in ("0", "false", "no", "off")
        else:
            asked = bool(getattr(sys.stderr, "isatty", lambda: False)())
    if not asked:
        return False
    try:
        import tqdm  # noqa: F401
    except ImportError:
        return False
    return True


def bar(iterable: Iterable | None = None, *, total: int | None = None, desc: str | None = None,
        unit: str = "it", leave: bool = True, asked: bool | None = None) -> Any:
    """A ``tqdm`` bar on stderr (see `enabled`), or a silent stand-in with the same
    ``update`` / ``set_postfix_str`` / ``set_description`` / ``close`` calls, iterable like it."""
    if enabled(asked):
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc=desc, unit=unit, leave=leave, file=sys.stderr,
                    dynamic_ncols=True)
    return _Silent(iterable)


class Ticker:
    """One step per finished item of ``total``: the bar moves and shows ``text`` when bars show
    (`enabled`), else ``text`` goes to stderr as a line when ``lines`` is true (a log keeps
    them), else nothing. ``asked`` as for `enabled` (False: no bar, and no lines either)."""

    def __init__(self, total: int, desc: str, *, unit: str = "it", asked: bool | None = None,
                 lines: bool = True) -> None:
        self.shown = enabled(asked)
        self.lines = lines and asked is not False
        self.done, self.total = 0, total
        self._bar = bar(total=total, desc=desc, unit=unit, asked=self.shown)

    def __call__(self, text: str) -> None:
        self.done += 1
        if self.shown:
            self._bar.set_postfix_str(text, refresh=False)
            self._bar.update()
        elif self.lines:
            print(f"  [{self.done}/{self.total}] {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        self._bar.close()


class _Silent:
    """What a bar does when it does not show: iterate, and ignore everything else."""

    disable = True

    def __init__(self, iterable: Iterable | None) -> None:
        self._iterable = iterable

    def __iter__(self) -> Iterator:
        return iter(self._iterable if self._iterable is not None else ())

    def __enter__(self) -> _Silent:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def update(self, n: int = 1) -> None:
        return None

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        return None

    def set_postfix(self, *args: Any, **kwargs: Any) -> None:
        return None

    def set_description(self, desc: str | None = None, refresh: bool = True) -> None:
        return None

    def close(self) -> None:
        return None
