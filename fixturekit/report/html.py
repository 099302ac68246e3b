"""report.html: one self-contained page an engineer reads offline.

Everything is inline (styles, the vendored model-viewer, the page's own script, the GLB as a
``data:`` URI, the charts as SVG), so the file works from ``file://`` with no network request.
The page is the template ``assets/report.html`` filled with :func:`.style.page`; its styles are
``assets/base.css`` and ``assets/report.css``, its script ``assets/report.js``.
The tables are rendered here, in Python, so they read without script; the script only sorts
them, fills the details panel and switches the 3-D view. Every string that comes from the user
or the part file goes through :func:`.style.esc` (:func:`html.escape`), and embedded JSON has ``<``, ``>`` and ``&``
escaped so that nothing in it can close the ``<script>`` element.
"""

from __future__ import annotations

import base64
import hashlib
import logging
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import status as st
from ..tables import REJECTED_PER_STATUS
from . import plots
from .scene import MAX_SCENE_LAYOUTS, SceneInfo, built_fixture, scene_glb
from .style import BASE_CSS, asset_text, esc, fmt_value, page
from .writers import json_text

logger = logging.getLogger(__name__)

__all__ = ["CATEGORY_TEXT", "VIEWER_FILE", "VIEWER_VERSION", "render_report", "verdict_class", "viewer_script"]

#: the vendored viewer (fixturekit/report/assets/)
VIEWER_FILE = "model-viewer-umd.min.js"
VIEWER_VERSION = "@google/model-viewer 4.4.0"
#: rejected layouts listed per status in the page (layouts.csv keeps the same ones)
MAX_REJECTED_ROWS = REJECTED_PER_STATUS

#: the ray-shooting categories in words (Zheng & Qian 2006, section 4.3)
CATEGORY_TEXT = {
    "a": "category a: rank(T) < 6 and the centroid wrench is outside range(T); the contacts "
         "cannot balance some loads at all (the LP would be unbounded)",
    "b": "category b: rank(T) < 6 but the centroid wrench is in range(T); partial closure at "
         "best, not force-closure (whatever the LP value)",
    "c": "category c: full rank but p >= 1; the origin lies outside the convex hull of the "
         "primitive wrenches, so some load cannot be resisted",
    "d": "category d: force closure (full rank and p < 1); the safety factor is 1/p",
    "": "not scored (rejected before the force-closure test)",
}


def _sort_value(value: Any) -> str:
    """The cell's data-v: a number JavaScript parses, '' for missing."""
    if value is None or value is pd.NA:
        return ""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    return repr(v) if np.isfinite(v) else ""


def script_json(value: Any) -> str:
    """JSON safe inside ``<script type="application/json">``: no ``<``, ``>``, ``&`` characters."""
    text = json_text(value, indent=None)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def viewer_script() -> str:
    """The vendored model-viewer bundle, checked against assets/SHA256SUMS.

    Raises
    ------
    RuntimeError
        The bundle does not match its recorded checksum, or could close an inline script.
    """
    assets = resources.files(__package__) / "assets"
    data = (assets / VIEWER_FILE).read_bytes()
    sums = dict(line.split()[::-1] for line in (assets / "SHA256SUMS").read_text().splitlines() if line.strip())
    if hashlib.sha256(data).hexdigest() != sums.get(VIEWER_FILE):
        raise RuntimeError(f"{VIEWER_FILE} does not match its checksum in assets/SHA256SUMS")
    text = data.decode("utf-8")
    lowered = text.lower()
    if "</script" in lowered or "<script" in lowered:
        raise RuntimeError(f"{VIEWER_FILE} contains a <script tag and cannot be inlined")
    return text


# -- pieces of the page ----------------------------------------------------------------------------


def _definition_list(items: list[tuple[str, str]], cls: str = "facts") -> str:
    return f'<dl class="{cls}">' + "".join(f"<div><dt>{esc(k)}</dt><dd>{v}</dd></div>"
                                           for k, v in items) + "</dl>"


def _counts_table(counts: dict, caption: str) -> str:
    rows = []
    for key, value in counts.items():
        if isinstance(value, dict):
            inner = ", ".join(f"{esc(k)}: {esc(fmt_value(v))}" for k, v in value.items()) or "–"
            rows.append(f"<tr><th scope=row>{esc(key.replace('_', ' '))}</th><td>{inner}</td></tr>")
        else:
            rows.append(f"<tr><th scope=row>{esc(str(key).replace('_', ' '))}</th>"
                        f"<td class=num>{esc(fmt_value(value))}</td></tr>")
    return f'<table class="counts"><caption>{esc(caption)}</caption><tbody>{"".join(rows)}</tbody></table>'


#: ranked table: (column, header, tooltip, kind)
_RANKED_COLUMNS = [
    ("rank", "rank", "1 is the best by the configured ranking", "num"),
    ("layout_id", "layout", "layout id in layouts.csv and contacts.csv", "num"),
    ("buildable", "buildable", "built from the catalogue's elements on the baseplate grid (setup.html); "
     "– where the catalogue was not tried", "text"),
    # the fixture's figures first: what the default ranking orders by
    ("deterministic", "locates", "the locators fix the part uniquely (rank of the locator Jacobian is 6)", "text"),
    ("min_clamp_force", "clamp force", "least total clamp preload that holds every load case (N)", "num"),
    ("position_error", "position error", "worst-case displacement of the part for the locator tolerance "
     "(report units)", "num"),
    ("p", "p", "stability index; smaller is better; force closure iff p < 1", "num"),
    ("safety_factor", "safety factor", "1/p: how far the loads can grow before closure is lost", "num"),
    ("sigma", "σ", "least total normal force that balances the centroid wrench, 1/(1/p - 1)", "num"),
    ("accessibility", "accessibility", "fraction of the remaining surface a tool can still reach", "num"),
    ("min_clearance", "clearance", "least distance fixel to part or fixel to fixel (part units)", "num"),
    ("n_contacts", "fixels", "number of contacts (fixels)", "num"),
    ("placement_tolerance", "placement tol.", "every contact may move this far on its face with force "
     "closure kept (certified; part units)", "num"),
    ("faces", "faces", "face ids touched (faces.csv)", "text"),
]


def _ranked_table(ranked: pd.DataFrame, in_scene: set[int]) -> str:
    head = "".join(
        f'<th scope=col data-key="{c}" data-kind="{k}" title="{esc(tip)}" tabindex=0>'
        f'<span>{esc(h)}</span><span class="arrow" aria-hidden="true"></span></th>'
        for c, h, tip, k in _RANKED_COLUMNS)
    body = []
    for row in ranked.itertuples(index=False):
        rec = row._asdict()
        lid = int(rec["layout_id"])
        cells = []
        for c, _h, _tip, kind in _RANKED_COLUMNS:
            v = rec.get(c)
            if isinstance(v, (bool, np.bool_)) or v is pd.NA or v is None:
                v = fmt_value(v)
            text = esc(v) if kind == "text" else esc(fmt_value(v))
            dv = esc(v) if kind == "text" else esc(_sort_value(v))
            cells.append(f'<td data-v="{dv}" class="{kind}">{text}</td>')
        flag = "" if lid in in_scene else ' data-no-3d="1"'
        body.append(f'<tr data-layout="{lid}" tabindex=0{flag}>{"".join(cells)}</tr>')
    return (f'<table id="ranked" class="layouts"><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table>')


def _rejected_section(layouts: pd.DataFrame) -> str:
    rejected = layouts[layouts["status"] != st.OK]
    if rejected.empty:
        return ""
    order = [s for s in st.STATUSES if s in set(rejected["status"])]
    order += sorted(set(rejected["status"]) - set(order))
    parts = []
    for status in order:
        group = rejected[rejected["status"] == status]
        reasons = group["reason"].replace("", "(no reason given)").value_counts().head(5)
        reason_list = "".join(f"<li>{esc(r)} <span class=muted>({int(n)})</span></li>"
                              for r, n in reasons.items())
        shown = group.head(MAX_REJECTED_ROWS)
        rows = "".join(
            f'<tr data-layout="{int(r.layout_id)}"><td class=num>{int(r.layout_id)}</td>'
            f"<td>{esc(r.category or '–')}</td><td class=num>{esc(fmt_value(r.p))}</td>"
            f"<td class=num>{esc(fmt_value(r.min_clearance))}</td><td>{esc(r.faces)}</td><td>{esc(r.reason)}</td></tr>"
            for r in shown.itertuples(index=False))
        more = (f"<p class=muted>… and {len(group) - len(shown)} more of this status (counted in summary.json; "
                "--all-layouts writes them to layouts.csv).</p>"
                if len(group) > len(shown) else "")
        parts.append(
            f'<section class="status-group" data-status="{esc(status)}"><h3>{esc(status)} '
            f'<span class=muted>({len(group)}): {esc(st.DESCRIPTIONS.get(status, ""))}</span></h3>'
            f"<p>Most common reasons:</p><ul>{reason_list}</ul>"
            f'<table class="layouts rejected"><thead><tr><th>layout</th><th>category</th><th>p</th>'
            f"<th>clearance</th><th>faces</th><th>reason</th></tr></thead><tbody>{rows}</tbody></table>{more}"
            f"</section>")
    return (f'<details id="rejected"><summary><h2>Rejected layouts ({len(rejected)})</h2></summary>'
            + "".join(parts) + "</details>")


def _hardware_line(hardware: dict | None) -> str:
    """What the catalogue made of the best fixtures: how many are buildable, why the others are not."""
    if not hardware or not hardware.get("built"):
        return ""
    why = "; ".join(f"{esc(reason)} ({n})" for reason, n in hardware.get("rejected", {}).items())
    return (f'<br><span class="muted" id="hardware">Catalogue ({esc(hardware.get("catalog", ""))}): '
            f'{int(hardware["buildable"])} of the best {int(hardware["built"])} fixtures can be built'
            + (f"; not buildable: {why}" if why else "") + ".</span>")


def verdict_class(verdict: str) -> str:
    """The verdict box's colour: "bad" (red) for a part not located or not held, "mixed" (amber) for
    one located and held but not buildable from the catalogue or located poorly, else "good"."""
    text = str(verdict)
    if text.startswith(("Does not", "No fixture")) or "does not hold" in text:
        return "bad"
    if text.startswith("Locates the part poorly") or " Not buildable from " in text:
        return "mixed"
    return "good"


def _verdict(summary: dict, layouts: pd.DataFrame, units: str) -> str:
    best = summary.get("best")
    if best and summary.get("verdict") and summary.get("config", {}).get("fixture", {}).get("scheme") != "free":
        # the study's answer in words first (what a shop needs to know), then the closure figures
        return (f'<div class="verdict {verdict_class(summary["verdict"])}" id="verdict"><strong>{esc(summary["verdict"])}</strong>'
                f'<br><span class="muted">Layout #{int(best["layout_id"])}: '
                + (f'p &le; {esc(fmt_value(best["p"]))} (below the LP\'s certified accuracy)' if best.get("p_is_bound")
                   else f'p = {esc(fmt_value(best["p"]))}, safety factor {esc(fmt_value(best["safety_factor"]))}')
                + (f', clearance {esc(fmt_value(best["min_clearance"], 3))} {esc(units)}' if "min_clearance" in best else "")
                + "</span>" + _hardware_line(summary.get("hardware")) + "</div>")
    if best:
        return (f'<div class="verdict good" id="verdict"><strong>Best layout #{int(best["layout_id"])}</strong>: '
                + (f'p &le; {esc(fmt_value(best["p"]))} (below the LP\'s certified accuracy), safety factor '
                   f'&ge; {esc(fmt_value(best["safety_factor"]))}' if best.get("p_is_bound") else
                   f'p = {esc(fmt_value(best["p"]))}, safety factor {esc(fmt_value(best["safety_factor"]))}')
                + (f', accessibility {esc(fmt_value(best["accessibility"], 3))}' if "accessibility" in best else "")
                + (f', clearance {esc(fmt_value(best["min_clearance"], 3))} {esc(units)}' if "min_clearance" in best else "")
                + "</div>")
    rejected = layouts[layouts["status"] != st.OK]
    items = []
    for status, n in rejected["status"].value_counts().head(4).items():
        reasons = rejected.loc[rejected["status"] == status, "reason"]
        reasons = reasons[reasons != ""]
        common = f": most often “{esc(reasons.value_counts().index[0])}”" if len(reasons) else ""
        items.append(f"<li><strong>{esc(status)}</strong> ({int(n)}) – "
                     f"{esc(st.DESCRIPTIONS.get(status, ''))}{common}</li>")
    evaluated = len(layouts)
    # the note is the stage that emptied the pipeline and what to change (study.tabulate.why_nothing)
    note = str(summary.get("note") or "").rstrip(". ")
    why = f'<p id="why-nothing">Why: {esc(note)}.</p>' if note else ""
    return ('<div class="verdict bad" id="verdict"><strong>No accessible force-closure layout found.</strong> '
            f"{why}{evaluated} layout{'s' if evaluated != 1 else ''} evaluated"
            + (f"; the main rejection reasons:<ul>{''.join(items)}</ul>" if items else ".") + "</div>")


def _layout_details(ranked: pd.DataFrame, contacts: pd.DataFrame) -> dict[str, Any]:
    """Per ranked layout: its figures and contacts, for the details panel."""
    cols = ["contact", "role", "face_id", "x", "y", "z", "nx", "ny", "nz", "normal_force", "xi_bound"]
    mine = contacts[contacts["layout_id"].isin(ranked["layout_id"])].sort_values(["layout_id", "contact"]).copy()
    # a coordinate that is 0 but for rounding (5.6e-14 after the set-up's turn) reads 0
    for group, scale in ((["x", "y", "z"], float(np.abs(mine[["x", "y", "z"]].to_numpy(float)).max(initial=1.0))),
                         (["nx", "ny", "nz"], 1.0)):
        values = mine[group].to_numpy(float)
        mine[group] = np.where(np.abs(values) <= 1e-12 * scale, 0.0, values)
    grouped = {int(k): g[cols].to_numpy(dtype=object).tolist() for k, g in mine.groupby("layout_id")}
    out = {}
    for row in ranked.itertuples(index=False):
        lid = int(row.layout_id)
        out[str(lid)] = {
            "rank": None if pd.isna(row.rank) else int(row.rank),
            "status": str(row.status), "category": str(row.category),
            "category_text": CATEGORY_TEXT.get(str(row.category), str(row.category)),
            "reason": str(row.reason), "p": row.p, "safety_factor": row.safety_factor,
            "sigma": row.sigma, "accessibility": row.accessibility, "min_clearance": row.min_clearance,
            "wrench_rank": int(row.wrench_rank), "residual": row.residual, "faces": str(row.faces),
            "contacts": grouped.get(lid, []),
        }
    return out


def _charts(layouts: pd.DataFrame, summary: dict) -> str:
    # only full-rank layouts: for them p < 1 is force closure; category b's LP value is a trap
    full_rank = layouts[layouts["category"].isin(["c", "d"])]
    n_b = int((layouts["category"] == "b").sum())
    statuses = layouts["status"].value_counts()
    order = [s for s in st.STATUSES if s in statuses.index] + sorted(set(statuses.index) - set(st.STATUSES))
    cats = summary.get("categories") or {c: int((layouts["category"] == c).sum()) for c in "abcd"}
    cat_labels = [c for c in ("a", "b", "c", "d") if c in cats]
    cat_colors = {"a": "#9b59b6", "b": "#e67e22", "c": "#c0392b", "d": "#2e8b57"}
    return ('<div class="charts">'
            + f"<figure>{plots.p_histogram(full_rank['p'].to_numpy(dtype=float))}"
              "<figcaption>p of the full-rank layouts (categories c and d); left of the line is force "
              "closure." + (f" The {n_b} rank-deficient layouts of category b are left out: their LP "
                            "value is not a closure measure." if n_b else "") + "</figcaption></figure>"
            + "<figure>" + plots.bar_chart(
                [s.replace("_", " ").lower() for s in order], [int(statuses[s]) for s in order],
                title="layouts by status", x_label="status",
                colors=["#2e8b57" if s == st.OK else "#c0392b" for s in order])
            + "<figcaption>Layouts by status (ok: accessible force closure)</figcaption></figure>"
            + "<figure>" + plots.bar_chart(
                cat_labels, [int(cats[c]) for c in cat_labels], title="layouts by category",
                x_label="ray-shooting category", colors=[cat_colors[c] for c in cat_labels])
            + "<figcaption>Categories of the force-closure test (d: force closure)</figcaption></figure>"
            + "</div>")


def _search_note(summary: dict) -> str:
    """How the search went and why it stopped, in words, and its progress as a chart."""
    search = summary.get("search") or {}
    if "stop" not in search:
        return ""
    if search["stop"] == "scheme":  # a scheme builds its layouts: no search stopped
        text = f"Scheme {esc(search.get('scheme', {}).get('scheme', ''))}: {esc(search.get('stop_reason', ''))}"
    else:
        text = (f"Search: {esc(search.get('strategy', ''))}; stopped: <strong>{esc(search['stop'])}</strong> "
                f"({esc(search.get('stop_reason', ''))})")
    if search.get("starts"):
        text += f"; {int(search['starts'])} local searches, {int(search.get('rounds', 0))} improving moves"
    if search.get("refined"):
        text += (f"; {int(search['refined'])} layouts refined on the surface "
                 f"({int(search.get('refine_evaluated', 0))} more LPs"
                 + (", converged" if search.get("refine_converged") else ", stopped by its round limit") + ")")
    if search.get("seed_layouts"):
        text += f"; {int(search['seed_layouts'])} warm-start layouts"
    chart = ""
    if search.get("history"):
        chart = (f'<figure id="search-history">{plots.best_p_history(search["history"])}'
                 "<figcaption>Best accessible p found by the discrete search against layouts evaluated "
                 "(before the continuous refinement).</figcaption></figure>")
    return f'<p id="search-stop">{text}.</p>' + chart


def _facts(result, summary: dict) -> list[tuple[str, str]]:
    """The header's facts about the part and the study's main settings (name: HTML)."""
    part, config = result.part, result.config
    units = str(part.units)
    extents = np.asarray(part.mesh.extents, dtype=float)
    size = " × ".join(fmt_value(v, 5) for v in extents) + f" {units}"
    return [
        ("part", f'<span id="part-name">{esc(part.name)}</span>'),
        ("units", esc(units)),
        ("size", esc(size)),
        ("triangles", esc(len(part.mesh.faces))),
        ("smooth faces", esc(len(result.faces.kind))),
        ("contacts per layout", esc(_contacts_fact(config, result.layouts))),
        ("friction μ", esc(fmt_value(config.mu))),
        ("cone sides", esc(config.cone_sides)),
        ("ranked by", esc(config.rank_key() if hasattr(config, "rank_key") else config.ranking.rank_by)),
        ("fixturekit", esc(summary.get("version", ""))),
        *([("set-up", esc(f"{summary['setup']['pose']}, up ("
                          + ", ".join(fmt_value(x, 3) for x in summary["setup"]["up"]) + ")"))]
          if summary.get("setup") and config.fixture.scheme != "free" else []),
    ]


def _contacts_fact(config, layouts: pd.DataFrame) -> str:
    fx = config.fixture
    sizes = sorted(set(layouts["n_contacts"].tolist())) if len(layouts) else [config.contacts]
    if fx.scheme == "free" or len(sizes) != 1 or sizes[0] != fx.n_locators() + fx.n_clamps():
        size = " to ".join(map(str, sorted({sizes[0], sizes[-1]})))
        return f"{size} ({fx.n_clamps()} clamp{'s' if fx.n_clamps() != 1 else ''})"
    return f"{fx.n_locators()} locators ({fx.scheme}) + {fx.n_clamps()} clamps"


def _warnings(summary: dict, part, config) -> str:
    """The part's load warnings, and how many layouts the LP could not score."""
    warnings = list(summary.get("warnings", part.warnings))
    out = ('<ul class="warnings" id="warnings">' + "".join(f"<li>{esc(w)}</li>" for w in warnings) + "</ul>"
           if warnings else "")
    counts = summary.get("counts", {})
    n_failed = int(counts.get("layouts_solver_failed", 0) or 0)
    if n_failed:
        out += (f'<p class="warnings" id="solver-failures">{n_failed} of {int(counts.get("layouts_scored", 0))} '
                "scored layouts were not scored: the LP failed with every solver "
                f"({esc(config.closure.lp_solver)}"
                + (f", then {esc(config.closure.fallback_solver)}" if config.closure.fallback_solver else "")
                + "); they are listed as SOLVER_FAILED.</p>")
    return out


def _ranked_section(ranked: pd.DataFrame, n_ranked: int, scene: SceneInfo) -> tuple[str, str]:
    """The ranked table (or a line saying there is none) and notes on what the 3-D view shows."""
    if len(ranked):
        shown = (f"the top {len(ranked)} of {n_ranked}" if n_ranked > len(ranked) else f"all {n_ranked}")
        table = (
            f"<p class=muted>Showing {shown} accessible force-closure layouts (layouts.csv holds the same; "
            "--all-layouts writes every evaluated layout). Click a column header to sort, a row to show its "
            "fixels and contacts.</p>"
            + _ranked_table(ranked, set(scene.layout_ids)))
    else:
        table = "<p>No accessible force-closure layout to show.</p>"
    notes = []
    if scene.simplified:
        notes.append(f"The part mesh is simplified for display: {scene.part_triangles} of "
                     f"{scene.source_triangles} triangles.")
    if len(ranked) > len(scene.layout_ids):
        notes.append(f"Fixels are drawn for the top {MAX_SCENE_LAYOUTS} layouts.")
    return table, "".join(f"<p class=note>{esc(n)}</p>" for n in notes)


def _viewer(part_name: str, scene: SceneInfo, scene_notes: str) -> str:
    """The 3-D view of the part and the selected layout's fixels (or, for a layout built from the
    catalogue, its plate and elements), with its tools and details panel."""
    glb_uri = "data:model/gltf-binary;base64," + base64.b64encode(scene.glb).decode("ascii")
    x, y, z = scene.frame_centre
    # framed on the part and its elements: a whole baseplate in view would make the part a speck
    framing = (f'camera-target="{x:.6g}m {y:.6g}m {z:.6g}m" camera-orbit="-35deg 65deg {2.0 * scene.frame_radius:.6g}m" '
               if scene.built_layout is not None else 'camera-orbit="-35deg 65deg auto" ')
    built = scene.built_layout is not None
    shows = "the selected layout's fixels, or for the built one its plate and catalogue elements" if built \
        else "the fixels of the selected layout"
    key = ('rank 1 as built: the baseplate and the catalogue elements (<span class="key locator">locators</span>, '
           '<span class="key clamp">clamps</span>), the bodies of fixture-best.glb; other layouts: fixels'
           if built else
           'fixels: <span class="key locator">locators</span>, <span class="key clamp">clamps</span>')
    return "".join([
        '<div class="side"><model-viewer id="viewer" camera-controls interaction-prompt="none" ' + framing +
        'shadow-intensity="0.4" exposure="1.05" tone-mapping="neutral" '
        f'alt="{esc(part_name)} with {shows}" src="{glb_uri}"'
        + (f' data-built-layout="{scene.built_layout}"' if built else "") + '></model-viewer>',
        '<div class="viewer-tools"><label><input type="checkbox" id="see-through" checked> see-through '
        'part</label> <span class=muted>drag to turn, scroll to zoom; faces coloured by face id; '
        f'{key}; '
        '<span class="key force">blue arrows</span>: contact forces along the inward normals, length '
        'proportional to the normal force</span></div>',
        scene_notes,
        '<div id="details" aria-live="polite"></div></div>',
    ])


def _overview(layouts: pd.DataFrame, summary: dict) -> str:
    """Charts and the count tables: per stage, category, status, and time per stage."""
    counts = summary.get("counts", {})
    categories = summary.get("categories", {})
    statuses = summary.get("statuses", {})
    timings = summary.get("timings", {})
    return "".join([
        '<section id="overview"><h2>Overview</h2>', _search_note(summary), _charts(layouts, summary),
        '<div class="count-tables">',
        _counts_table(counts, "counts per stage") if counts else "",
        _counts_table(categories, "layouts per category") if categories else "",
        _counts_table(statuses, "layouts per status") if statuses else "",
        _counts_table({k: f"{float(v):.3f} s" for k, v in timings.items()}, "time per stage") if timings else "",
        "</div></section>",
    ])


def _fmt_point(values) -> str:
    return "(" + ", ".join(fmt_value(float(v), 4) for v in values) + ")"


def _fixture_sections(summary: dict, contacts: pd.DataFrame, units: str) -> str:
    """The Locating and Clamping sections for the best analysed layout (summary["fixture"])."""
    fx = summary.get("fixture") or {}
    layout = fx.get("layout")
    if not layout:
        return ""
    lid = layout["layout_id"]
    own = contacts[contacts["layout_id"] == lid]
    faces = own["face_id"].to_numpy()
    out = []
    if layout.get("locating"):
        out.append(_locating_section(fx, layout, faces, units))
    if layout.get("clamping"):
        out.append(_clamping_section(fx, layout["clamping"], faces))
    elif layout.get("locating"):
        out.append('<section id="clamping"><h2>Clamping</h2><p>No load cases are configured ([[loads]] in the '
                   "study file, or fixture.mass / fixture.density for gravity), so no clamp force is "
                   "computed.</p></section>")
    return "".join(out)


def _locating_section(fx: dict, layout: dict, faces: np.ndarray, units: str) -> str:
    """The Locating section: the locators, the Jacobian's figures, free motions, errors."""
    lid = layout["layout_id"]
    loc = layout["locating"]
    free = loc["free_motions"]
    spin = loc.get("spin")
    motions = ("<ul>" + "".join(f"<li>{esc(t)}</li>" for t in free) + "</ul>") if free else \
        ("<p>None that moves its surface: the locators fix the part's position uniquely up to its spin.</p>" if spin
         else "<p>None: the locators fix the part's position uniquely (deterministic location).</p>")
    if spin:
        motions += (f"<p>The part is a body of revolution: its spin ({esc(spin)}) moves no surface, so "
                    "the locators leave it free and it is not counted (the clamps' friction holds it).</p>")
    tol = fx.get("tolerance")
    locs = [f"contact {i} (face {int(faces[i])})" for i in loc["locators"]]
    items = [
        ("layout", esc(lid)),
        ("scheme", esc(fx.get("scheme", ""))),
        ("locators", esc(", ".join(locs))),
        ("rank of J", esc(f"{loc['rank']} of 6" + (" (deterministic)" if loc["deterministic"] else "")
                          + (", the spin counted as fixed" if spin else ""))),
        ("|det J|", esc(f"{fmt_value(loc['det'], 4)} {units}³")),
        ("D / A / E-optimality", esc(f"{fmt_value(loc['d_optimality'], 4)} / {fmt_value(loc['a_optimality'], 4)} / "
                                     f"{fmt_value(loc['e_optimality'], 4)}")
         + f" <span class=muted>(moments over the locators' RMS spread, {esc(fmt_value(loc['length'], 4))} "
           f"{esc(units)})</span>"),
    ]
    if tol is not None and np.isfinite(loc.get("worst_error", np.nan)):
        items += [
            ("locator tolerance", esc(f"±{fmt_value(tol, 4)} {units}")),
            ("worst-case position error", esc(f"{fmt_value(loc['worst_error'], 4)} {units} at vertex "
                                              f"{_fmt_point(loc['worst_point'])}")),
            ("RSS position error", esc(f"{fmt_value(loc['rss_error'], 4)} {units}")),
        ]
    if loc.get("loading_direction") is not None:
        d = loc["loading_direction"]
        items.append(("loading direction", esc(f"v {_fmt_point(d[:3])}, ω {_fmt_point(d[3:])}")
                      + " <span class=muted>(a motion that lifts the part off every locator: "
                        "clamp against it)</span>"))
    if layout.get("placement_tolerance") is not None and np.isfinite(layout["placement_tolerance"]):
        items.append(("placement tolerance", esc(f"{fmt_value(layout['placement_tolerance'], 4)} {units}")
                      + " <span class=muted>(every contact may move this far on its face with force "
                        "closure kept; a certified lower bound)</span>"))
    warn = f'<p class="warnings">{esc(loc["warning"])}</p>' if loc.get("warning") else ""
    return ('<section id="locating"><h2>Locating</h2>' + _definition_list(items)
            + "<h3>Free motions</h3>" + motions + warn + "</section>")


def _clamping_section(fx: dict, cl: dict, faces: np.ndarray) -> str:
    """The Clamping section: the verdict, the clamp preloads and the locators' forces per load case."""
    names = fx.get("load_cases") or []
    verdict = ("The clamps hold every load case." if cl["holds"] else
               "No clamp preloads" + (" within the rating" if fx.get("clamp_rating") else "")
               + " hold every load case: some load pulls the part off a locator that no clamp or "
                 "friction opposes.")
    rows = []
    for k, (c, f) in enumerate(zip(cl["clamp_contacts"], cl["clamp_forces"], strict=True)):
        rows.append(f"<tr><th scope=row>clamp {k + 1}: contact {c} (face {int(faces[c])})</th>"
                    f"<td class=num>{esc(fmt_value(f, 4))}</td></tr>")
    clamp_table = ('<table class="counts"><caption>clamp preloads (N), shared by every load case</caption>'
                   f"<tbody>{''.join(rows)}</tbody></table>")
    head = "".join(f"<th scope=col>contact {c}</th>" for c in cl["locator_contacts"])
    body = []
    for name, forces, carry in zip(names, cl["locator_forces"], cl["carrying"], strict=True):
        cells = "".join(f"<td class=num>{esc(fmt_value(f, 4))}{' *' if k else ''}</td>"
                        for f, k in zip(forces, carry, strict=True))
        body.append(f"<tr><th scope=row>{esc(name)}</th>{cells}</tr>")
    loc_table = ('<table class="counts"><caption>locator normal forces (N) per load case (* carries the load)</caption>'
                 f"<thead><tr><th></th>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>")
    chart = ""
    if cl["holds"] and cl["clamp_forces"]:
        labels = [f"clamp {k + 1}" for k in range(len(cl["clamp_forces"]))]
        chart = ("<figure>" + plots.force_chart(labels, cl["clamp_forces"], title="clamp preloads",
                                                  x_label="clamp")
                 + "<figcaption>Least clamp preloads that hold every load case</figcaption></figure>")
    capacity = cl.get("capacity")
    cap = ""
    if capacity is not None and not (isinstance(capacity, float) and np.isnan(capacity)):
        cap = (f"<p>Load capacity with clamps rated {esc(fmt_value(fx.get('clamp_rating'), 4))} N: "
               f"{esc(fmt_value(capacity, 4))} × the load cases.</p>")
    total = f" Total clamp force {esc(fmt_value(cl['total_clamp_force'], 4))} N." if cl["holds"] else ""
    return ('<section id="clamping"><h2>Clamping</h2>'
            f"<p>Load cases: {esc(', '.join(names))}. {esc(verdict)}{total}</p>" + cap
            + '<div class="charts">' + chart + '<div class="count-tables">' + clamp_table + loc_table
            + "</div></div></section>")


#: render_report's default: the built fixture is worked out from the result
_FROM_RESULT = object()


def render_report(result, *, viewer_src: str | None = None, built=_FROM_RESULT) -> str:
    """The text of report.html for ``result``.

    Parameters
    ----------
    result : StudyResult
    viewer_src : str, optional
        A relative URL of the model-viewer bundle (a batch's shared assets folder); by default
        the bundle is inlined.
    built : BuiltFixture or None, optional
        The rank-1 fixture as built (:func:`~fixturekit.report.scene.built_fixture`, computed from
        ``result`` by default): the 3-D view draws it, the plate and the catalogue elements, in
        place of that layout's fixels.

    Returns
    -------
    str
    """
    part, config, layouts, contacts = result.part, result.config, result.layouts, result.contacts
    summary = result.summary or {}
    units = str(part.units)
    ranked = layouts[layouts["rank"].notna()].sort_values("rank", kind="mergesort").head(int(config.ranking.report_top))
    selected = int(ranked["layout_id"].iloc[0]) if len(ranked) else None
    if built is _FROM_RESULT:
        built = built_fixture(result)
    scene: SceneInfo = scene_glb(result, ranked["layout_id"].to_numpy(), selected=selected, built=built)
    ranked_html, scene_notes = _ranked_section(ranked, int(layouts["rank"].notna().sum()), scene)
    config_dict = summary.get("config") or config.to_dict()
    data = {"layouts": _layout_details(ranked, contacts), "selected": selected, "units": units,
            "scene_layouts": list(scene.layout_ids)}
    viewer = (f'<script src="{esc(viewer_src)}"></script>' if viewer_src
              else f"<script>{viewer_script()}</script>")
    return page(
        "report.html",
        # the page is offline by construction: the policy forbids every network fetch and allows
        # inline code and data: URIs (and, with a shared viewer script, file: scripts)
        script_file=" file:" if viewer_src else "",
        title=esc(f"fixturekit report: {part.name}"),
        css=BASE_CSS + asset_text("report.css"),
        part=esc(part.name),
        facts=_definition_list(_facts(result, summary)),
        warnings=_warnings(summary, part, config),
        verdict=_verdict(summary, layouts, units),
        ranked=ranked_html,
        viewer=_viewer(part.name, scene, scene_notes),
        fixture=_fixture_sections(summary, contacts, units),
        overview=_overview(layouts, summary),
        rejected=_rejected_section(layouts),
        config=esc(json_text(config_dict)),
        version=esc(summary.get("version", "")),
        viewer_version=esc(VIEWER_VERSION),
        data=script_json(data),
        viewer_script=viewer,
        script=asset_text("report.js"),
    )


def viewer_asset_bytes() -> bytes:
    """The vendored bundle's bytes (for a batch's shared assets folder), checksum-verified."""
    return viewer_script().encode("utf-8")


def asset_relative(out_dir: Path, assets_dir: Path) -> str:
    """URL of the viewer in ``assets_dir`` relative to a report in ``out_dir``."""
    import os

    rel = os.path.relpath(assets_dir / VIEWER_FILE, out_dir)
    return Path(rel).as_posix()
