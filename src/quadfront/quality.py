"""The quality report of a quad mesh: one definition, used by the CLI, the benchmarks and RL.

Conventions: points are ``(n, 2)`` float64, quads ``(m, 4)`` int, counter-clockwise. Corner ``i``
of a quad is its vertex ``quads[:, i]``; its two edges run to the next and the previous vertex.
Angles are in degrees, measured counter-clockwise from the edge to the next vertex to the edge
to the previous one, in ``[0, 360)``: a reflex corner of a counter-clockwise quad reads above
180 degrees, every corner of a clockwise one too.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .topology import unique_edges

__all__ = [
    "TABLE2_COLUMNS",
    "boundary_ideal",
    "format_summary",
    "per_quad_aspect_ratio",
    "per_quad_rs",
    "per_quad_scaled_jacobian",
    "r_ep",
    "r_fin",
    "report",
    "table2_row",
]

#: Paper Table 2 column headers, by the keys of :func:`table2_row`.
TABLE2_COLUMNS: dict[str, str] = {
    "mesh_size": "Mesh Size [Vert#, Elem#]",
    "aspect_ratio": "Aspect Ratio [Best, Worst]",
    "valence": "Valence [EP, cEP]",
    "angle": "Angle [Min, Max]",
    "jacobian": "Jacobian [Worst, Best]",
    "time": "Time (s)",
}


# ---------------------------------------------------------------------------------------------
# per-corner and per-quad geometry
# ---------------------------------------------------------------------------------------------

_NEXT = np.array([1, 2, 3, 0])
_PREV = np.array([3, 0, 1, 2])


def _as_arrays(points: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    qs = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
    return pts, qs


def _corners(points: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per corner, corner-major ``(4, m)``: cross and dot of its two edges, and edge lengths.

    ``lengths[i]`` is the edge from vertex ``i`` to vertex ``i + 1``. Corner-major rows keep
    the reductions over the four corners elementwise (fast) instead of along a short axis.
    """
    ids = quads.T
    x = np.ascontiguousarray(points[:, 0])[ids]
    y = np.ascontiguousarray(points[:, 1])[ids]
    ex = x[_NEXT] - x                              # e[i] = p[i+1] - p[i]
    ey = y[_NEXT] - y
    px = ex[_PREV]                                 # e[i-1] = p[i] - p[i-1]
    py = ey[_PREV]
    # corner i: e1 = e[i] (to next), e2 = -e[i-1] (to previous)
    cross = px * ey - py * ex
    dot = -(ex * px + ey * py)
    lengths = np.hypot(ex, ey)
    return cross, dot, lengths


def _min4(a: np.ndarray) -> np.ndarray:
    return np.minimum(np.minimum(a[0], a[1]), np.minimum(a[2], a[3]))


def _max4(a: np.ndarray) -> np.ndarray:
    return np.maximum(np.maximum(a[0], a[1]), np.maximum(a[2], a[3]))


def _corner_sj(cross: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Scaled Jacobian per corner ``(4, m)``, 0 at a corner with a zero-length edge."""
    denom = lengths * lengths[_PREV]
    out = np.zeros_like(cross)
    np.divide(cross, denom, out=out, where=denom > 0)
    return out


def _corner_angles(cross: np.ndarray, dot: np.ndarray) -> np.ndarray:
    """Inner angle per corner ``(4, m)`` in degrees, in ``[0, 360)``."""
    return np.degrees(np.arctan2(cross, dot)) % 360.0


QUAD_CHUNK = 1 << 16
"""Quads whose corners are computed at a time by the per-quad measures (their nine (4, k)
temporaries stay a few MB; the values are elementwise, the same in one go)."""


def _chunked(fn, points: np.ndarray, quads: np.ndarray, chunk: int | None = None) -> np.ndarray:
    """``fn(pts, qs)`` (``(m,)`` or ``(..., m)`` per quad) over the quads ``chunk`` (default
    ``QUAD_CHUNK``) at a time."""
    chunk = QUAD_CHUNK if chunk is None else chunk
    pts, qs = _as_arrays(points, quads)
    if len(qs) <= chunk:
        return fn(pts, qs)
    return np.concatenate([fn(pts, qs[s:s + chunk]) for s in range(0, len(qs), chunk)],
                          axis=-1)


def _sj(pts: np.ndarray, qs: np.ndarray) -> np.ndarray:
    cross, _, lengths = _corners(pts, qs)
    return _min4(_corner_sj(cross, lengths))


def corner_sj(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Scaled Jacobian per corner ``(4, m)`` (``_corner_sj``), in chunks of quads."""
    return _chunked(lambda p, q: _corner_sj(*_corners(p, q)[::2]), points, quads)


def per_quad_scaled_jacobian(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Scaled Jacobian per quad ``(m,)``: min over corners of ``cross(e1, e2) / (|e1| |e2|)``."""
    return _chunked(_sj, points, quads)


def per_quad_aspect_ratio(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Aspect ratio per quad ``(m,)``: longest edge over shortest (inf for a zero-length edge)."""
    def one(pts, qs):
        lengths = _corners(pts, qs)[2]
        return _aspect(_min4(lengths), _max4(lengths))
    return _chunked(one, points, quads)


def _aspect(lmin: np.ndarray, lmax: np.ndarray) -> np.ndarray:
    out = np.full_like(lmin, np.inf)
    np.divide(lmax, lmin, out=out, where=lmin > 0)
    return out


def _rs(angles: np.ndarray, lmin: np.ndarray, lmax: np.ndarray, sj: np.ndarray) -> np.ndarray:
    """Paper eq. 11 from corner angles ``(4, m)``, per-quad edge extremes and scaled Jacobian."""
    ratio = np.zeros_like(lmax)
    np.divide(lmin, lmax, out=ratio, where=lmax > 0)
    prod = (_min4(angles) / 90.0) * (2.0 - _max4(angles) / 90.0) * ratio
    prod = np.where(sj > 0, np.clip(prod, 0.0, 1.0), 0.0)
    return np.cbrt(prod)


def per_quad_rs(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Squareness ``R^s`` per quad ``(m,)``, paper eq. 11; 0 for an inverted or non-convex quad.

    ``R^s = cbrt(min(theta) / 90 * (2 - max(theta) / 90) * min(l) / max(l))``, in ``[0, 1]``.
    """
    def one(pts, qs):
        cross, dot, lengths = _corners(pts, qs)
        sj = _min4(_corner_sj(cross, lengths))
        return _rs(_corner_angles(cross, dot), _min4(lengths), _max4(lengths), sj)
    return _chunked(one, points, quads)


def boundary_ideal(angle_deg: np.ndarray) -> np.ndarray:
    """The ideal number of quads at a boundary vertex of interior angle ``angle_deg`` (degrees):
    round(angle / 90), at least 1 (a straight boundary 2, a right-angle corner 1)."""
    return np.maximum(1, np.rint(np.asarray(angle_deg) / 90.0)).astype(np.int64)


def r_ep(n_ep: int, n_cep: int, n_vertices: int) -> float:
    """EP penalty ``R^ep = (1 - N_ep / N_tot) (1 - N_cep / N_tot)``, paper eq. 12."""
    if n_vertices <= 0:
        return 1.0
    return float((1.0 - n_ep / n_vertices) * (1.0 - n_cep / n_vertices))


def r_fin(rs: np.ndarray, rep: float) -> float:
    """Total reward ``R_fin = mean(R^s_i R^ep) + min(R^s_i R^ep)``, paper eq. 13."""
    rs = np.asarray(rs, dtype=np.float64)
    if rs.size == 0:
        return 0.0
    r = rs * rep
    return float(r.mean() + r.min())


# ---------------------------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------------------------


def report(
    points: np.ndarray,
    quads: np.ndarray,
    boundary_vertices: np.ndarray | None = None,
    *,
    time_s: float | None = None,
) -> dict[str, Any]:
    """The quality report of DESIGN.md, as a JSON-serialisable dict of plain ints and floats.

    Keys: ``vertices``, ``quads``; ``angle_min``, ``angle_max`` (degrees, all corners);
    ``sj_worst``, ``sj_mean``, ``sj_best`` (per-quad scaled Jacobian: min, mean, max);
    ``aspect_best``, ``aspect_worst``; ``ep``, ``ep_frac`` (interior vertices of valence != 4,
    fraction of all vertices); ``cep``, ``cep_frac`` (edges joining two EPs);
    ``boundary_irregular``, ``boundary_irregular_frac`` (mesh boundary vertices whose number of
    quads differs from the ideal of their angle, ``boundary_ideal``); ``rs_mean``,
    ``rs_min`` (eq. 11); ``r_ep`` (eq. 12); ``r_fin`` (eq. 13); ``time_s`` when given.
    Statistics of an empty mesh are None.

    ``boundary_vertices`` (ids or an ``(n,)`` bool mask) overrides the boundary found from the
    mesh (vertices on edges used by exactly one quad); EPs are counted among the others.
    Vertices used by no quad are neither counted as EPs nor excluded from ``vertices``.
    """
    pts, qs = _as_arrays(points, quads)
    n, m = len(pts), len(qs)
    out: dict[str, Any] = {"vertices": int(n), "quads": int(m)}

    if m:
        cross, dot, lengths = _corners(pts, qs)
        sj = _min4(_corner_sj(cross, lengths))
        angles = _corner_angles(cross, dot)
        lmin, lmax = _min4(lengths), _max4(lengths)
        aspect = _aspect(lmin, lmax)
        rs = _rs(angles, lmin, lmax, sj)
        out.update(
            angle_min=float(angles.min()),
            angle_max=float(angles.max()),
            sj_worst=float(sj.min()),
            sj_mean=float(sj.mean()),
            sj_best=float(sj.max()),
            aspect_best=float(aspect.min()),
            aspect_worst=float(aspect.max()),
        )
    else:
        rs = np.empty(0)
        out.update(
            dict.fromkeys(
                ("angle_min", "angle_max", "sj_worst", "sj_mean", "sj_best",
                 "aspect_best", "aspect_worst"),
                None,
            )
        )

    edges, counts = unique_edges(qs, n)
    val = np.bincount(edges.ravel(), minlength=n).astype(np.int64)
    if boundary_vertices is None:
        on_boundary = np.zeros(n, dtype=bool)
        on_boundary[edges[counts == 1].ravel()] = True
    else:
        bv = np.asarray(boundary_vertices)
        if bv.dtype == bool:
            on_boundary = bv.reshape(n).copy()
        else:
            on_boundary = np.zeros(n, dtype=bool)
            on_boundary[bv.astype(np.int64).ravel()] = True
    is_ep = (~on_boundary) & (val != 4) & (val > 0)
    n_ep = int(is_ep.sum())
    n_cep = int((is_ep[edges[:, 0]] & is_ep[edges[:, 1]]).sum()) if len(edges) else 0
    rep = r_ep(n_ep, n_cep, n)
    n_birr = 0
    if m:
        mesh_boundary = np.zeros(n, dtype=bool)
        mesh_boundary[edges[counts == 1].ravel()] = True
        angle_sum = np.bincount(qs.ravel(), weights=angles.T.ravel(), minlength=n)
        n_quads = np.bincount(qs.ravel(), minlength=n)
        n_birr = int((mesh_boundary & (n_quads != boundary_ideal(angle_sum))).sum())
    out.update(
        boundary_irregular=n_birr,
        boundary_irregular_frac=float(n_birr / n) if n else 0.0,
        ep=n_ep,
        ep_frac=float(n_ep / n) if n else 0.0,
        cep=n_cep,
        cep_frac=float(n_cep / n) if n else 0.0,
        rs_mean=float(rs.mean()) if m else None,
        rs_min=float(rs.min()) if m else None,
        r_ep=rep,
        r_fin=r_fin(rs, rep) if m else None,
    )
    if time_s is not None:
        out["time_s"] = float(time_s)
    return out


def table2_row(rep: dict[str, Any]) -> dict[str, Any]:
    """The paper's Table 2 columns from a report; headers in :data:`TABLE2_COLUMNS`.

    ``mesh_size`` [vert, elem], ``aspect_ratio`` [best, worst], ``valence`` [EP, cEP],
    ``angle`` [min, max] (degrees), ``jacobian`` [worst, best], ``time`` (s, None if unknown).
    """
    return {
        "mesh_size": [rep["vertices"], rep["quads"]],
        "aspect_ratio": [rep["aspect_best"], rep["aspect_worst"]],
        "valence": [rep["ep"], rep["cep"]],
        "angle": [rep["angle_min"], rep["angle_max"]],
        "jacobian": [rep["sj_worst"], rep["sj_best"]],
        "time": rep.get("time_s"),
    }


def format_summary(rep: dict[str, Any]) -> str:
    """One line: counts, time, scaled Jacobian headline and the EP fraction."""
    head = f"{rep['quads']} quads, {rep['vertices']} vertices"
    if rep.get("time_s") is not None:
        head += f", {rep['time_s']:.2f} s"
    if rep.get("sj_worst") is None:
        return head
    return (
        f"{head}; scaled Jacobian worst {rep['sj_worst']:.2f} mean {rep['sj_mean']:.2f}; "
        f"EP {100.0 * rep['ep_frac']:.1f}%"
    )
