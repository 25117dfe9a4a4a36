"""Atomic file writes shared by io.py and plot.py: nothing partial is left on failure."""
from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from quadfront.errors import QuadfrontError


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a fresh temporary path next to ``path``; rename it into place on success, else delete it."""
    parent = path.parent
    if not parent.is_dir():
        raise QuadfrontError(f"cannot write '{path}': directory '{parent}' does not exist")
    tmp = fresh_temp(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise QuadfrontError(f"cannot write '{path}': {exc.strerror or exc}") from exc
        raise


def fresh_temp(path: Path) -> Path:
    """Create an empty, uniquely named file beside ``path`` (mode from the umask, like open)."""
    for _ in range(100):
        tmp = path.with_name(f".{path.stem}.{secrets.token_hex(4)}.tmp{path.suffix}")
        try:
            fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise QuadfrontError(f"cannot write '{path}': {exc.strerror or exc}") from exc
        os.close(fd)
        return tmp
    raise QuadfrontError(f"cannot write '{path}': no free temporary name")
