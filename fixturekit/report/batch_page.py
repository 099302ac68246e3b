"""The batch's index.html: one row per part, linking its report (self-contained, every string escaped)."""

from __future__ import annotations

import urllib.parse

from .. import __version__
from .style import BASE_CSS, esc, fmt_cell

__all__ = ["index_html"]


def index_html(table, config_dict: dict, *, version: str = __version__) -> str:
    """The batch's index page: one row per part, linking its report (self-contained, escaped)."""
    n_ok = int((table["status"] == "ok").sum())
    rows = []
    for r in table.itertuples(index=False):
        name = esc(r.part)
        if r.status == "ok" and r.report:
            name = f'<a href="{esc(urllib.parse.quote(r.report, safe="/=,+"))}">{name}</a>'
        rows.append(
            f'<tr class="{esc(r.status)}"><td>{name}</td><td>{esc(r.status)}</td>'
            f'<td class="num">{fmt_cell(r.best_p, ".4g")}</td><td class="num">{fmt_cell(r.best_layout_id)}</td>'
            f'<td class="num">{fmt_cell(r.faces)}</td><td class="num">{fmt_cell(r.candidates)}</td>'
            f'<td class="num">{fmt_cell(r.layouts)}</td><td class="num">{fmt_cell(r.force_closure)}</td>'
            f'<td class="num">{fmt_cell(r.ranked)}</td><td class="num">{fmt_cell(r.seconds, ".1f")}</td>'
            f'<td>{"yes" if r.cached else ""}</td><td>{esc(r.error)}</td></tr>')
    settings = ", ".join(f"{k} = {esc(str(config_dict.get(k)))}" for k in ("units", "contacts", "mu", "cone_sides", "seed"))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>fixturekit batch</title>
<style>{BASE_CSS}</style></head><body>
<h1>fixturekit batch</h1>
<p>{len(table)} part(s): {n_ok} ok, {len(table) - n_ok} failed. <span class="muted">{settings};
fixturekit {esc(version)}.</span></p>
<table><thead><tr><th>part</th><th>status</th><th>best p</th><th>best layout</th><th>faces</th>
<th>candidates</th><th>layouts</th><th>force-closure</th><th>ranked</th><th>seconds</th>
<th>cached</th><th>error</th></tr></thead>
<tbody>
{chr(10).join(rows)}
</tbody></table>
<p class="muted">p is the stability index (smaller is better; below 1 is force closure); the best
layout is the rank-1 accessible force-closure layout of each part's report.</p>
</body></html>
"""
