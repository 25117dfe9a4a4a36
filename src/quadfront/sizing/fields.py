"""Size fields h(x, y): a number, a callable, Gmsh-like distance thresholds, background grids,
minima of them; ``field`` reads every form ``quadfront.mesh(size=...)`` and the CLI's JSON take
(the formats: ``quadfront.sizing``)."""
from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field as _dfield
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from ..errors import SizeError

__all__ = ["Constant", "Distance", "Field", "Function", "Grid", "Min", "field", "read_json"]

class Field:
    """A size field h(x, y) in domain units; ``field(x, y)`` is vectorised."""

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def lower_bound(self) -> float | None:
        """The smallest size it asks for, when known without sampling."""
        return None

    def sample(self, lo: np.ndarray, cell: float, nx: int, ny: int) -> np.ndarray:
        """(ny, nx) sizes at the nodes lo + cell * (i, j)."""
        x = lo[0] + cell * np.arange(nx)
        y = lo[1] + cell * np.arange(ny)
        X, Y = np.meshgrid(x, y)
        return self(X, Y)


@dataclass(frozen=True)
class Constant(Field):
    h: float

    def __call__(self, x, y):
        return np.full(np.shape(x), self.h)

    def lower_bound(self):
        return self.h


class Function(Field):
    """A user callable h(x, y), its output checked (positive, finite, the input's shape)."""

    def __init__(self, fn: Callable) -> None:
        self.fn = fn

    def __call__(self, x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        try:
            out = self.fn(x, y)
            out = np.broadcast_to(np.asarray(out, dtype=np.float64), x.shape)
        except Exception:  # not vectorised (math.sin, if ...): point by point
            try:
                out = np.vectorize(lambda a, b: float(self.fn(a, b)))(x, y)
            except Exception as exc:
                raise SizeError(f"the size function h(x, y) failed: "
                                f"{type(exc).__name__}: {exc}".splitlines()[0]) from None
        bad = ~(np.isfinite(out) & (out > 0))
        if bad.any():
            k = np.unravel_index(int(np.argmax(bad)), bad.shape)
            raise SizeError(f"the size function h(x, y) gives {float(out[k]):g} at "
                            f"({x[k]:.6g}, {y[k]:.6g}); sizes must be positive and finite")
        return np.array(out)


def _positive(name: str, v: Any, zero: bool = False) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise SizeError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(f) or f < 0 or (f == 0 and not zero):
        raise SizeError(f"{name} must be a {'non-negative' if zero else 'positive'} finite "
                        f"number, got {v!r}")
    return f


def _xy(obj: Any, name: str, min_points: int) -> np.ndarray:
    try:
        a = np.asarray(obj, dtype=np.float64)
    except (TypeError, ValueError):
        raise SizeError(f"{name} must be a list of (x, y) pairs") from None
    if a.size == 0 and min_points == 0:
        return np.zeros((0, 2))
    if a.ndim != 2 or a.shape[1] != 2 or len(a) < min_points or not np.isfinite(a).all():
        raise SizeError(f"{name} must be a list of at least {max(min_points, 1)} finite (x, y) "
                        f"pairs")
    return a


@dataclass(frozen=True)
class Distance(Field):
    """Gmsh's Distance + Threshold: h_min within dist_min of the points and polylines,
    h_max beyond dist_max, linear in the distance between."""

    points: Any = ()
    curves: Any = ()
    h_min: float = 0.0
    h_max: float = 0.0
    dist_min: float = 0.0
    dist_max: float = 0.0
    _segs: np.ndarray = _dfield(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        pts = _xy(self.points if len(self.points) else np.zeros((0, 2)), "distance 'points'", 0)
        curves = tuple(_xy(c, f"distance curve {k}", 2) for k, c in enumerate(self.curves))
        h_min = _positive("h_min", self.h_min)
        h_max = _positive("h_max", self.h_max)
        d0 = _positive("dist_min", self.dist_min, zero=True)
        d1 = _positive("dist_max", self.dist_max, zero=True)
        if not len(pts) and not curves:
            raise SizeError("a distance field needs 'points' or 'curves'")
        if h_min > h_max:
            raise SizeError(f"h_min ({h_min:g}) must not exceed h_max ({h_max:g})")
        if d0 > d1:
            raise SizeError(f"dist_min ({d0:g}) must not exceed dist_max ({d1:g})")
        segs = [np.stack([c[:-1], c[1:]], axis=1) for c in curves]
        segs.append(np.stack([pts, pts], axis=1))
        for k, v in (("points", pts), ("curves", curves), ("h_min", h_min), ("h_max", h_max),
                     ("dist_min", d0), ("dist_max", d1), ("_segs", np.concatenate(segs))):
            object.__setattr__(self, k, v)

    def threshold(self, d: np.ndarray) -> np.ndarray:
        if self.dist_max == self.dist_min:
            return np.where(d <= self.dist_min, self.h_min, self.h_max)
        t = np.clip((d - self.dist_min) / (self.dist_max - self.dist_min), 0.0, 1.0)
        return self.h_min + t * (self.h_max - self.h_min)

    def distance(self, x, y) -> np.ndarray:
        """Distance of each point to the points and polylines (brute force, in chunks)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        p = np.stack([x.ravel(), y.ravel()], axis=1)
        a, b = self._segs[:, 0], self._segs[:, 1]
        ab = b - a
        ll = np.einsum("ij,ij->i", ab, ab)
        out = np.empty(len(p))
        step = max(1, 4_000_000 // max(len(a), 1))
        for s in range(0, len(p), step):
            q = p[s:s + step, None, :] - a[None]
            t = np.clip(np.einsum("kij,ij->ki", q, ab) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
            out[s:s + step] = np.sqrt(((q - t[..., None] * ab) ** 2).sum(-1)).min(axis=1)
        return out.reshape(x.shape)

    def __call__(self, x, y):
        return self.threshold(self.distance(x, y))

    def lower_bound(self):
        return self.h_min

    def sample(self, lo, cell, nx, ny):
        # the nearest of the points and of the curves sampled at cell / 2, propagated over
        # the grid (exact at the nodes near the sources, within a fraction of a cell elsewhere)
        src = [self.points]
        for c in self.curves:
            seg = np.linalg.norm(np.diff(c, axis=0), axis=1)
            n = np.maximum(np.ceil(seg / (0.5 * cell)), 1).astype(np.int64)
            t = np.concatenate([np.arange(k) / k for k in n.tolist()])
            i = np.repeat(np.arange(len(seg)), n)
            src.append(c[i] + t[:, None] * (c[i + 1] - c[i]))
            src.append(c[-1:])
        s = np.concatenate(src)
        return self.threshold(_nearest_distance(nx, ny, float(lo[0]), float(lo[1]), cell,
                                                np.ascontiguousarray(s[:, 0]),
                                                np.ascontiguousarray(s[:, 1])))


@dataclass(frozen=True)
class Grid(Field):
    """A background grid: ``h[j, i]`` at ``(x[i], y[j])``, bilinear between, clamped outside."""

    x: Any
    y: Any
    h: Any

    def __post_init__(self) -> None:
        try:
            x, y, h = (np.asarray(v, dtype=np.float64) for v in (self.x, self.y, self.h))
        except (TypeError, ValueError):
            raise SizeError("a size grid needs numeric arrays x, y and h") from None
        if x.ndim != 1 or y.ndim != 1 or len(x) < 2 or len(y) < 2:
            raise SizeError("a size grid needs 1-d arrays x and y of at least 2 values each")
        if h.shape != (len(y), len(x)):
            raise SizeError(f"a size grid's h must have shape (len(y), len(x)) = "
                            f"({len(y)}, {len(x)}), got {h.shape}")
        if not (np.all(np.diff(x) > 0) and np.all(np.diff(y) > 0)):
            raise SizeError("a size grid's x and y must be strictly increasing")
        if not (np.isfinite(x).all() and np.isfinite(y).all()):
            raise SizeError("a size grid's x and y must be finite")
        if not (np.isfinite(h).all() and (h > 0).all()):
            raise SizeError("a size grid's h must be positive and finite everywhere")
        for k, v in (("x", x), ("y", y), ("h", h)):
            object.__setattr__(self, k, v)

    @classmethod
    def read(cls, path: str | Path) -> Grid:
        """A grid from a ``.npz`` file with arrays x, y and h (no pickles)."""
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in ("x", "y", "h") if k not in z.files]
                if missing:
                    raise SizeError(f"size grid {path} lacks the array(s) {', '.join(missing)} "
                                    f"(needs x, y and h)")
                return cls(z["x"], z["y"], z["h"])
        except (OSError, ValueError) as exc:
            raise SizeError(f"cannot read the size grid {path}: {exc}".splitlines()[0]) from None

    def __call__(self, x, y):
        return _bilinear(self.x, self.y, self.h, np.asarray(x, float), np.asarray(y, float))

    def lower_bound(self):
        return float(self.h.min())


@dataclass(frozen=True)
class Min(Field):
    """The smallest of several fields."""

    fields: tuple

    def __call__(self, x, y):
        return np.minimum.reduce([f(x, y) for f in self.fields])

    def lower_bound(self):
        b = [f.lower_bound() for f in self.fields]
        return None if any(v is None for v in b) else min(b)

    def sample(self, lo, cell, nx, ny):
        return np.minimum.reduce([f.sample(lo, cell, nx, ny) for f in self.fields])


def _bilinear(gx: np.ndarray, gy: np.ndarray, h: np.ndarray, x: np.ndarray,
              y: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of h (len(gy), len(gx)) at (x, y), clamped to the grid."""
    x = np.clip(x, gx[0], gx[-1])
    y = np.clip(y, gy[0], gy[-1])
    i = np.clip(np.searchsorted(gx, x, side="right") - 1, 0, len(gx) - 2)
    j = np.clip(np.searchsorted(gy, y, side="right") - 1, 0, len(gy) - 2)
    u = (x - gx[i]) / (gx[i + 1] - gx[i])
    v = (y - gy[j]) / (gy[j + 1] - gy[j])
    return ((1 - v) * ((1 - u) * h[j, i] + u * h[j, i + 1])
            + v * ((1 - u) * h[j + 1, i] + u * h[j + 1, i + 1]))


def field(spec: Any, base: Path | None = None) -> Field:
    """The size field ``spec`` describes (see the module docstring). Raises SizeError."""
    if isinstance(spec, Field):
        return spec
    if isinstance(spec, bool):
        raise SizeError(f"size must be a number or a size field, got {spec!r}")
    if isinstance(spec, (int, float, np.integer, np.floating)):
        return Constant(_positive("size", spec))
    if isinstance(spec, (str, Path)):
        path = Path(spec) if base is None or Path(spec).is_absolute() else base / spec
        suffix = path.suffix.lower()
        if suffix == ".npz":
            return Grid.read(path)
        if suffix == ".json":
            return read_json(path)
        try:
            return Constant(_positive("size", float(spec)))
        except ValueError:
            raise SizeError(f"size must be a positive number, a .json size field or a .npz "
                            f"grid, got {spec!r}") from None
    if isinstance(spec, dict):
        return _from_dict(spec, base)
    if isinstance(spec, (list, tuple)):
        if not spec:
            raise SizeError("an empty list of size fields")
        members = tuple(field(s, base) for s in spec)
        return members[0] if len(members) == 1 else Min(members)
    if callable(spec):
        return Function(spec)
    raise SizeError(f"size must be a number, a callable h(x, y) or a size field, "
                    f"got a {type(spec).__name__}")


_DISTANCE_KEYS = {"type", "points", "curves", "h_min", "h_max", "dist_min", "dist_max"}


def _from_dict(spec: dict, base: Path | None) -> Field:
    kind = spec.get("type")
    if kind == "distance":
        extra = set(spec) - _DISTANCE_KEYS
        if extra:
            raise SizeError(f"unknown key(s) in a distance field: {', '.join(sorted(extra))}")
        missing = [k for k in ("h_min", "h_max", "dist_min", "dist_max") if k not in spec]
        if missing:
            raise SizeError(f"a distance field needs {', '.join(missing)}")
        return Distance(points=spec.get("points", ()), curves=spec.get("curves", ()),
                        h_min=spec["h_min"], h_max=spec["h_max"], dist_min=spec["dist_min"],
                        dist_max=spec["dist_max"])
    if kind == "grid":
        if not isinstance(spec.get("file"), str):
            raise SizeError("a grid field needs \"file\": the path of a .npz with x, y and h")
        return Grid.read(Path(spec["file"]) if base is None else base / spec["file"])
    raise SizeError(f"unknown size field type {kind!r} (expected \"distance\" or \"grid\")")


def read_json(path: str | Path) -> Field:
    """The size field of a JSON file (the CLI's ``--size-field``)."""
    path = Path(path)
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SizeError(f"cannot read the size field {path}: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SizeError(f"malformed JSON in the size field {path}: {exc}") from None
    return field(obj, path.parent)


@njit(cache=True)
def _nearest_distance(nx, ny, x0, y0, cell, sx, sy):
    """(ny, nx) distance from the nodes (x0 + i cell, y0 + j cell) to the nearest source
    point (sx, sy): exact in the 5 x 5 nodes around each source, then the nearest source
    propagated from the neighbours by forward and backward sweeps (Danielsson)."""
    best = np.full((ny, nx), np.inf)
    near = np.full((ny, nx), -1, np.int64)
    for k in range(sx.shape[0]):
        ci = int(round((sx[k] - x0) / cell))
        cj = int(round((sy[k] - y0) / cell))
        for j in range(max(cj - 2, 0), min(cj + 3, ny)):
            for i in range(max(ci - 2, 0), min(ci + 3, nx)):
                d = (x0 + i * cell - sx[k]) ** 2 + (y0 + j * cell - sy[k]) ** 2
                if d < best[j, i]:
                    best[j, i] = d
                    near[j, i] = k
    di = np.array([-1, -1, 0, 1, 1, 1, 0, -1])
    dj = np.array([0, -1, -1, -1, 0, 1, 1, 1])
    for _rep in range(2):
        for sweep in range(2):
            lo, hi = (0, 4) if sweep == 0 else (4, 8)
            for jj in range(ny):
                j = jj if sweep == 0 else ny - 1 - jj
                for ii in range(nx):
                    i = ii if sweep == 0 else nx - 1 - ii
                    px = x0 + i * cell
                    py = y0 + j * cell
                    for m in range(lo, hi):
                        a = i + di[m]
                        b = j + dj[m]
                        if a < 0 or a >= nx or b < 0 or b >= ny:
                            continue
                        k = near[b, a]
                        if k < 0 or k == near[j, i]:
                            continue
                        d = (px - sx[k]) ** 2 + (py - sy[k]) ** 2
                        if d < best[j, i]:
                            best[j, i] = d
                            near[j, i] = k
    return np.sqrt(best)
