"""The batch's index.html: one row per part, linking its report (self-contained, every string escaped)."""

from __future__ import annotations

import urllib.parse

from .. import __version__
from .style import BASE_CSS, THUMBNAIL_SIZE, esc, fmt_cell, page

__all__ = ["index_html"]


def index_html(table, config_dict: dict, *, version: str = __version__) -> str:
    """The batch's index page: one row per part, linking its report (self-contained, escaped)."""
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
        rows.append(
            f'<tr class="{esc(r.status)}"><td class="thumb">{picture}</td><td>{name}<div class="verdict">{verdict}</div></td>'
            f'<td>{esc(r.status)}</td>'
            f'<td class="num">{fmt_cell(r.best_p, ".4g")}</td><td class="num">{fmt_cell(r.best_layout_id)}</td>'
            f'<td class="num">{fmt_cell(r.faces)}</td><td class="num">{fmt_cell(r.candidates)}</td>'
            f'<td class="num">{fmt_cell(r.layouts)}</td><td class="num">{fmt_cell(r.force_closure)}</td>'
            f'<td class="num">{fmt_cell(r.ranked)}</td><td class="num">{fmt_cell(r.seconds, ".1f")}</td>'
            f'<td>{"yes" if r.cached else ""}</td><td>{esc(r.error)}</td></tr>')
    # a scheme's layout size is the scheme's, not "contacts"
    scheme = str((config_dict.get("fixture") or {}).get("scheme", "free"))
    keys = ("units", "contacts", "mu", "cone_sides", "seed") if scheme == "free" else ("units", "mu", "cone_sides", "seed")
    settings = ("" if scheme == "free" else f"scheme = {esc(scheme)}, ") + \
        ", ".join(f"{k} = {esc(str(config_dict.get(k)))}" for k in keys)
    header = "".join(f"<th>{h}</th>" for h in ("fixture", "part", "status", "best p", "best layout", "faces", "candidates",
                                                "layouts", "force-closure", "ranked", "seconds", "cached", "error"))
    return page("batch.html", css=BASE_CSS, n_parts=str(len(table)), n_ok=str(n_ok), n_failed=str(len(table) - n_ok),
                settings=settings, version=esc(version), header=header, rows="\n".join(rows))
