"""The batch's index.html: one row per part, linking its report (self-contained, every string escaped)."""

from __future__ import annotations

import urllib.parse

import pandas as pd

from .. import __version__
from .style import BASE_CSS, THUMBNAIL_SIZE, esc, fmt_cell, page

__all__ = ["index_html"]


#: the index's own rules: a not-buildable reason reads as a phrase, figures keep their unit
_CSS = "\ntd[data-key=buildable] { min-width: 14em; }\ntd.num { white-space: nowrap; }\n"


def _value(v) -> str:
    """A cell's exact value for ``data-v`` (repr of a float, "" when missing)."""
    text = fmt_cell(v)
    return esc(repr(float(v)) if text and isinstance(v, float) else text)


def _fixture_cells(r) -> str:
    """A scheme study's figures: locates, buildable (and why not), elements, clamp force, position error."""
    buildable = getattr(r, "buildable", None)
    if buildable is None or buildable is pd.NA or (isinstance(buildable, float) and buildable != buildable):
        built = ""
    elif bool(buildable):
        built = "yes"
    else:
        reason = str(getattr(r, "build_reason", "") or "")
        built = "no" + (f": {esc(reason)}" if reason else "")
    unit = esc(str(getattr(r, "length_unit", "") or ""))
    err = getattr(r, "position_error", None)
    force = getattr(r, "clamp_force", None)
    locates = str(getattr(r, "locates", "") or "")
    ranked = getattr(r, "ranked", None)
    # a study that ranked nothing has no fixture to locate with
    shown = locates or ("no fixture" if r.status == "ok" and fmt_cell(ranked) == "0" else "")
    cells = [
        ("locates", esc(shown), esc(locates), ""),
        ("buildable", built, "" if built == "" else str(bool(buildable)).lower(), ""),
        ("elements", fmt_cell(getattr(r, "elements", None)), _value(getattr(r, "elements", None)), "num"),
        ("clamp_force", fmt_cell(force, ".0f") + (" N" if fmt_cell(force) else ""), _value(force), "num"),
        ("position_error", fmt_cell(err, ".3g") + (f" {unit}" if fmt_cell(err) else ""), _value(err), "num"),
    ]
    return "".join(f'<td data-key="{k}" data-v="{v}"' + (f' class="{c}"' if c else "") + f">{text}</td>"
                   for k, text, v, c in cells)


def index_html(table, config_dict: dict, *, version: str = __version__) -> str:
    """The batch's index page: one row per part, linking its report (self-contained, escaped).

    A scheme study (3-2-1, N-2-1) leads with what a fixture engineer needs per part, each from the
    part's summary.json: whether rank 1 locates the part, whether it was built from the catalogue
    (and why not), its elements, total clamp force (N) and position error; p and the search's counts
    follow. A grasp study (scheme "free") leads with p."""
    scheme = str((config_dict.get("fixture") or {}).get("scheme", "free"))
    fixture = scheme != "free"
    n_ok = int((table["status"] == "ok").sum())
    rows = []
    for r in table.itertuples(index=False):
        name = esc(r.part)
        picture = ""
        if r.status == "ok" and r.report:
            href = esc(urllib.parse.quote(r.report, safe="/=,+"))
            name = f'<a href="{href}">{name}</a>'
            thumbnail = getattr(r, "thumbnail", "")
            if thumbnail:  # the rank-1 fixture, drawn by the worker (report/thumbnail.py)
                picture = (f'<a href="{href}"><img class="thumb" src="{esc(urllib.parse.quote(thumbnail, safe="/=,+"))}" '
                           f'width="{THUMBNAIL_SIZE[0]}" height="{THUMBNAIL_SIZE[1]}" alt="rank-1 fixture of {esc(r.part)}"></a>')
        verdict = esc(getattr(r, "verdict", "") or "")
        counts = (f'<td class="num">{fmt_cell(r.layouts)}</td><td class="num">{fmt_cell(r.force_closure)}</td>'
                  f'<td class="num">{fmt_cell(r.ranked)}</td>')
        best = (f'<td class="num" data-key="best_p">{fmt_cell(r.best_p, ".4g")}</td>'
                f'<td class="num">{fmt_cell(r.best_layout_id)}</td>')
        lead = (_fixture_cells(r) + best + f'<td class="num">{fmt_cell(r.ranked)}</td>') if fixture else (
            best + f'<td class="num">{fmt_cell(r.faces)}</td><td class="num">{fmt_cell(r.candidates)}</td>' + counts)
        rows.append(
            f'<tr class="{esc(r.status)}" data-part="{esc(r.part)}"><td class="thumb">{picture}</td>'
            f'<td>{name}<div class="verdict">{verdict}</div></td><td>{esc(r.status)}</td>' + lead +
            f'<td class="num">{fmt_cell(r.seconds, ".1f")}</td>'
            f'<td>{"yes" if r.cached else ""}</td><td>{esc(r.error)}</td></tr>')
    # a scheme's layout size is the scheme's, not "contacts"
    keys = ("units", "contacts", "mu", "cone_sides", "seed") if scheme == "free" else ("units", "mu", "cone_sides", "seed")
    settings = ("" if scheme == "free" else f"scheme = {esc(scheme)}, ") + \
        ", ".join(f"{k} = {esc(str(config_dict.get(k)))}" for k in keys)
    heads = (("fixture", "part", "status", "locates", "buildable", "elements", "clamp force", "position error",
              "best p", "best layout", "ranked") if fixture else
             ("fixture", "part", "status", "best p", "best layout", "faces", "candidates", "layouts", "force-closure",
              "ranked"))
    header = "".join(f"<th>{h}</th>" for h in (*heads, "seconds", "cached", "error"))
    note = ("locates: rank 1's locators fix the part (locator rank 6); buildable: rank 1 realised with the "
            "catalogue's elements on the baseplate grid; clamp force: its least total clamp preload that holds "
            "every load case; position error: its worst for the locator tolerance. " if fixture else "")
    return page("batch.html", css=BASE_CSS + _CSS, n_parts=str(len(table)), n_ok=str(n_ok), n_failed=str(len(table) - n_ok),
                settings=settings, version=esc(version), header=header, rows="\n".join(rows), note=note)
