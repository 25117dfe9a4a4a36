"""The paper benchmark's results as text: Table 2 (plain text and Markdown), quadfront's
R_fin against Gmsh's, the problems, the boundary-layer footnote; and the figures (each
domain's mesh with its extraordinary points and zooms on the hardest places).

Every function takes the records of `quadfront.bench.paper_run.run`.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadfront.bench.paper import paper_domain
from quadfront.bench.tables import fmt, pct, table

__all__ = [
    "TEXT_HEADERS",
    "compared_policies",
    "comparison_lines",
    "comparisons",
    "failure_reason",
    "figure_policy",
    "hardest_windows",
    "layer_lines",
    "problem_lines",
    "status_word",
    "table_markdown",
    "table_text",
    "write_figures",
]


# --------------------------------------------------------------------------- results


def failure_reason(rec: dict[str, Any]) -> str:
    """Why a record has no valid mesh: its error, else its first reasons."""
    return rec.get("error") or "; ".join(rec.get("reasons") or []) or "unknown"


def compared_policies(records: Sequence[dict[str, Any]]) -> list[str]:
    """The policies checked against Gmsh: rl when it ran, else every policy that ran."""
    ran = list(dict.fromkeys(p for r in records for p in r["quadfront"]))
    return ["rl"] if "rl" in ran else ran


def comparisons(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per domain, compared policy and Gmsh boundary: is quadfront's R_fin >= Gmsh's?

    An invalid or failed quadfront mesh counts as no; a Gmsh run without a valid all-quad
    mesh counts as yes (with a note); both are said in ``note``.
    """
    out = []
    for r in records:
        for policy in compared_policies(records):
            q = r["quadfront"].get(policy)
            if q is None:
                continue
            for boundary, g in r["gmsh"].items():
                row = {"domain": r["domain"], "policy": policy, "r_fin": q.get("r_fin"),
                       "gmsh_boundary": boundary, "gmsh_route": g.get("route"),
                       "gmsh_r_fin": g.get("r_fin") if g.get("valid") else None, "note": None}
                if not q.get("valid"):
                    row["ge"], row["note"] = False, "quadfront mesh not valid"
                elif not g.get("valid"):
                    row["ge"], row["note"] = True, "gmsh made no valid all-quad mesh"
                else:
                    row["ge"] = bool(q["r_fin"] >= g["r_fin"])
                out.append(row)
    return out


def _rows(records: Sequence[dict[str, Any]]) -> list[tuple[dict[str, Any], str, dict[str, Any]]]:
    """(domain record, mesher label, run record) in table order."""
    rows = []
    for r in records:
        for policy, q in r["quadfront"].items():
            rows.append((r, f"quadfront {policy}", q))
        for boundary, g in r["gmsh"].items():
            rows.append((r, f"gmsh {g.get('route')}" + (" @seeds" if boundary == "seeds" else ""),
                         g))
    return rows


def status_word(rec: dict[str, Any]) -> str:
    if rec.get("error"):
        return "ERROR"
    return "yes" if rec.get("valid") else "NO"


TEXT_HEADERS = ("domain", "mesher", "valid", "vert", "elem", "AR_best", "AR_worst", "EP", "EP%",
                "cEP", "cEP%", "ang_min", "ang_max", "SJ_worst", "SJ_best", "time_s", "R_fin")


def table_text(records: Sequence[dict[str, Any]]) -> str:
    """The plain-text table: one row per domain and mesher, Table 2's columns and R_fin."""
    rows = []
    last = None
    for r, label, rec in _rows(records):
        rows.append([
            r["domain"] if r["domain"] != last else "", label, status_word(rec),
            fmt(rec.get("vertices"), "d"), fmt(rec.get("quads"), "d"),
            fmt(rec.get("aspect_best"), ".2f"), fmt(rec.get("aspect_worst"), ".2f"),
            fmt(rec.get("ep"), "d"), fmt(pct(rec.get("ep_frac")), ".1f"),
            fmt(rec.get("cep"), "d"), fmt(pct(rec.get("cep_frac")), ".1f"),
            fmt(rec.get("angle_min"), ".1f"), fmt(rec.get("angle_max"), ".1f"),
            fmt(rec.get("sj_worst"), ".3f"), fmt(rec.get("sj_best"), ".3f"),
            fmt(rec.get("time_s"), ".2f"), fmt(rec.get("r_fin"), ".3f"),
        ])
        last = r["domain"]
    return table(TEXT_HEADERS, rows)


def _pair(a: Any, b: Any, spec: str) -> str:
    return f"[{fmt(a, spec)}, {fmt(b, spec)}]"


def table_markdown(records: Sequence[dict[str, Any]]) -> str:
    """The table as Markdown with the paper's Table 2 headers (`quality.TABLE2_COLUMNS`)."""
    from quadfront.quality import TABLE2_COLUMNS, table2_row

    head = ["Domain", "Mesher", TABLE2_COLUMNS["mesh_size"], TABLE2_COLUMNS["aspect_ratio"],
            TABLE2_COLUMNS["valence"], "EP, cEP (% of vertices)", TABLE2_COLUMNS["angle"],
            TABLE2_COLUMNS["jacobian"], TABLE2_COLUMNS["time"], "R_fin", "Valid"]
    lines = ["| " + " | ".join(h.replace("#", "\\#") for h in head) + " |",
             "|" + "|".join(["---"] * 2 + ["---:"] * (len(head) - 3) + [":---:"]) + "|"]
    last = None
    for r, label, rec in _rows(records):
        cells = [f"**{r['title']}**" if r["domain"] != last else "", label]
        if rec.get("quads"):
            t2 = table2_row(rec)
            cells += [
                "[{:,}, {:,}]".format(*t2["mesh_size"]),
                _pair(*t2["aspect_ratio"], ".1f"),
                "[{}, {}]".format(*t2["valence"]),
                f"{fmt(pct(rec['ep_frac']), '.1f')}, {fmt(pct(rec['cep_frac']), '.1f')}",
                f"[{fmt(t2['angle'][0], '.0f')}°, {fmt(t2['angle'][1], '.0f')}°]",
                _pair(*t2["jacobian"], ".2f"),
                fmt(t2["time"], ".2f"),
                fmt(rec.get("r_fin"), ".3f"),
            ]
        else:
            cells += ["-"] * 8
        cells.append(status_word(rec).lower())
        lines.append("| " + " | ".join(cells) + " |")
        last = r["domain"]
    return "\n".join(lines)


def comparison_lines(records: Sequence[dict[str, Any]]) -> list[str]:
    """Per domain: compared policy's R_fin against each Gmsh boundary's, and a tally."""
    comp = comparisons(records)
    lines = []
    for r in records:
        mine = [c for c in comp if c["domain"] == r["domain"]]
        for policy in dict.fromkeys(c["policy"] for c in mine):
            parts = []
            for c in (c for c in mine if c["policy"] == policy):
                where = "own boundary" if c["gmsh_boundary"] == "domain" else "on seeds"
                verdict = "yes" if c["ge"] else "no"
                if c["note"]:
                    verdict += f" ({c['note']})"
                parts.append(f"gmsh {where} {fmt(c['gmsh_r_fin'])}: {verdict}")
            lines.append(f"{r['domain']}: {policy} {fmt(comp_rfin(mine, policy))} >= "
                         + "; ".join(parts))
    for policy in dict.fromkeys(c["policy"] for c in comp):
        for boundary in dict.fromkeys(c["gmsh_boundary"] for c in comp):
            sel = [c for c in comp if c["policy"] == policy and c["gmsh_boundary"] == boundary]
            where = "its own boundary" if boundary == "domain" else "quadfront's seeds"
            lines.append(f"{policy}: R_fin >= gmsh ({where}) on {sum(c['ge'] for c in sel)} of "
                         f"{len(sel)} domains")
    return lines


def comp_rfin(rows: Sequence[dict[str, Any]], policy: str) -> float | None:
    for c in rows:
        if c["policy"] == policy:
            return c["r_fin"]
    return None


def problem_lines(records: Sequence[dict[str, Any]]) -> list[str]:
    """One line per mesh that is not valid (or failed), and per Gmsh route that was not."""
    lines = []
    for r in records:
        for policy, q in r["quadfront"].items():
            if not q.get("valid"):
                lines.append(f"{r['domain']} [quadfront {policy}]: {failure_reason(q)}")
            lay = q.get("layers")
            if lay and not lay.get("valid"):
                lines.append(f"{r['domain']} [quadfront {policy}, {lay['n']} layers]: {failure_reason(lay)}")
        for boundary, g in r["gmsh"].items():
            for route in g.get("routes", []):
                if not route["valid"]:
                    at = " @seeds" if boundary == "seeds" else ""
                    lines.append(f"{r['domain']} [gmsh {route['route']}{at}]: {route['why']}")
    return lines


def layer_lines(records: Sequence[dict[str, Any]]) -> list[str]:
    """The paper's footnote: worst aspect ratio without and with boundary layers."""
    lines = []
    for r in records:
        for policy, q in r["quadfront"].items():
            lay = q.get("layers")
            if not lay or lay.get("error"):
                continue
            lines.append(
                f"{r['domain']} [quadfront {policy}] with {lay['n']} boundary layers on the "
                f"holes: {'valid' if lay['valid'] else 'NOT valid'}, {lay['quads']} quads, "
                f"worst aspect ratio {fmt(q.get('aspect_worst'), '.1f')} -> "
                f"{fmt(lay['aspect_worst'], '.1f')}, worst scaled Jacobian "
                f"{fmt(lay['sj_worst'], '.2f')}")
    return lines


# --------------------------------------------------------------------------- figures


def hardest_windows(points: np.ndarray, quads: np.ndarray, size: float, count: int = 2
                    ) -> list[tuple[tuple[float, float, float, float], str]]:
    """Up to ``count`` zoom windows on the hardest places: (window, title).

    First the worst quad (lowest scaled Jacobian); then the densest cluster of extraordinary
    points (the EP with the most EPs within the window's half-width, the window centred on
    that cluster's mean) not overlapping the first window. Windows are squares of half-width
    ``max(4 size, 6 x the worst quad's mean edge)``, at most a quarter of the mesh's span,
    moved inside the mesh's bounding box.
    """
    from quadfront.plot import extraordinary_points
    from quadfront.quality import per_quad_scaled_jacobian

    points = np.asarray(points, dtype=np.float64)
    quads = np.asarray(quads, dtype=np.int64)
    if not len(quads):
        return []
    span = float(np.ptp(points, axis=0).max())
    sj = per_quad_scaled_jacobian(points, quads)
    worst = int(np.argmin(sj))
    corners = points[quads[worst]]
    edge = float(np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1).mean())
    half = min(max(4.0 * size, 6.0 * edge), 0.25 * span)

    lo, hi = points.min(axis=0), points.max(axis=0)

    def square(c: np.ndarray) -> tuple[float, float, float, float]:
        # moved inside the mesh's bounding box where it fits, so no window sticks out
        c = np.where(hi - lo > 2.0 * half, np.clip(c, lo + half, hi - half), 0.5 * (lo + hi))
        return (float(c[0] - half), float(c[1] - half), float(c[0] + half), float(c[1] + half))

    first = square(corners.mean(axis=0))
    out = [(first, f"worst quad: scaled Jacobian {sj[worst]:.2f}")]
    eps = points[extraordinary_points(points, quads)]
    if count > 1 and len(eps) >= 3:
        near = np.zeros(len(eps), dtype=np.int64)
        for start in range(0, len(eps), 512):  # chunks keep the distance matrix small
            d = np.linalg.norm(eps[start:start + 512, None, :] - eps[None, :, :], axis=2)
            near[start:start + 512] = (d <= half).sum(axis=1)
        for k in np.argsort(-near, kind="stable"):
            if near[k] < 3:
                break
            window = square(eps[np.linalg.norm(eps - eps[k], axis=1) <= half].mean(axis=0))
            if max(abs(window[0] - first[0]), abs(window[1] - first[1])) >= 2.0 * half:
                inside = int(((eps[:, 0] >= window[0]) & (eps[:, 0] <= window[2])
                              & (eps[:, 1] >= window[1]) & (eps[:, 1] <= window[3])).sum())
                out.append((window, f"densest EP cluster: {inside} EPs"))
                break
    return out[:count]


def figure_policy(record: dict[str, Any], choice: str = "auto") -> str | None:
    """The policy drawn for a domain: ``choice``, or for "auto" rl if it made a valid mesh,
    else the valid policy of highest R_fin (None when no policy made a valid mesh)."""
    q = record["quadfront"]
    if choice != "auto":
        return choice if choice in q and q[choice].get("quads") else None
    valid = {p: r for p, r in q.items() if r.get("valid")}
    if "rl" in valid:
        return "rl"
    if not valid:
        return None
    return max(valid, key=lambda p: valid[p]["r_fin"])


def write_figures(records: Sequence[dict[str, Any]],
                  meshes: dict[tuple[str, str], dict[str, np.ndarray]], out_dir: str | Path,
                  choice: str = "auto", dpi: int = 100) -> list[Path]:
    """One PNG per domain (``<domain>.png``): the mesh of the figure policy (`figure_policy`),
    EPs in red, the worst quad outlined in magenta, zooms on the hardest places
    (`hardest_windows`). Returns the paths written."""
    from quadfront.plot import save_png
    from quadfront.quality import per_quad_scaled_jacobian

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for r in records:
        policy = figure_policy(r, choice)
        if policy is None or (r["domain"], policy) not in meshes:
            continue
        m = meshes[(r["domain"], policy)]
        rec = r["quadfront"][policy]
        windows = hardest_windows(m["points"], m["quads"], r["size"])
        worst = int(np.argmin(per_quad_scaled_jacobian(m["points"], m["quads"])))
        spec = paper_domain(r["domain"])
        title = (f"{r['title']}: quadfront {policy}, {rec['quads']:,} quads, "
                 f"EP {fmt(pct(rec['ep_frac']), '.1f')} %, R_fin {fmt(rec['r_fin'])}"
                 + ("" if rec.get("valid") else " (NOT VALID)"))
        path = save_png(out_dir / f"{r['domain']}.png", m["points"], m["quads"], dpi=dpi,
                        width=10.0, title=title, color=spec.color, region=m["region"],
                        highlight=[worst],
                        zooms=[w for w, _ in windows], zoom_titles=[t for _, t in windows])
        written.append(path)
    return written
