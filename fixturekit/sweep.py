"""What-if sweeps: one part, a grid of configuration variants, run in parallel like a batch.

The grid is a mapping from configuration field names to lists of values: top-level names
(``mu``, ``contacts``), dotted section names (``fixel.tip_radius``) or section field names that
are unique (``tip_radius``), exactly as :meth:`StudyConfig.replace` takes them. Every combination
(the cartesian product, in the order given) is one variant.

- From Python: :func:`run_sweep` returns one row per variant (its parameters, counts, best p, best
  layout, seconds).
- From the command line: ``fixturekit sweep PART --out DIR --set NAME=V1,V2,...`` (repeatable)
  and/or a ``[sweep]`` table in the ``--config`` TOML file (``mu = [0.2, 0.5]``; section fields as
  ``"fixel.tip_radius" = [1.0, 2.0]`` or in a ``[sweep.fixel]`` sub-table); ``--set`` wins for a
  name given both ways. Values on the command line are parsed with the field's type (int, float,
  bool as true/false, ``none`` for an optional field, text; a tuple field such as
  ``candidates.keep_free`` takes ``;``-separated items). Writes one study folder per variant,
  ``sweep.csv`` and ``sweep.html``.

Variants run through the batch machinery (:func:`fixturekit.batch.run_jobs`) with the same
results store, so a sweep is resumable and a rerun with more values only runs the new ones.
Exit status of ``sweep_command``: 0 when every variant succeeded, 1 when some failed, 2 for bad
arguments (an unknown field or a bad value is a :class:`ConfigError` naming it).
"""

from __future__ import annotations

import dataclasses
import html
import itertools
import logging
import math
import numbers
import os
import tempfile
import types
import typing
import urllib.parse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .batch import (
    BATCH_COLUMNS,
    cli_progress,
    exit_status,
    make_job,
    progress_logging,
    rows_frame,
    run_on_engine,
    study_task,
)
from .config import StudyConfig, read_toml
from .errors import ConfigError, PartError
from .store import ResultStore, atomic_write_text

__all__ = ["parse_sets", "read_sweep_table", "run_sweep", "sweep_command", "sweep_grid", "sweep_html"]

log = logging.getLogger(__name__)

_TRUE = {"true", "yes", "on", "1"}
_FALSE = {"false", "no", "off", "0"}
_NONE = {"none", "null", ""}


# -- the grid -----------------------------------------------------------------------------------


def _field_type(name: str) -> Any:
    """The type hint of a configuration field named as :meth:`StudyConfig.replace` takes it."""
    StudyConfig().get(name)  # raises ConfigError for an unknown or ambiguous name
    hints = typing.get_type_hints(StudyConfig)
    sections = {f.name: hints[f.name] for f in dataclasses.fields(StudyConfig)
                if dataclasses.is_dataclass(hints[f.name])}
    if "." in name:
        section, key = name.split(".", 1)
        return typing.get_type_hints(sections[section])[key]
    if name in hints and name not in sections:
        return hints[name]
    for cls in sections.values():
        section_hints = typing.get_type_hints(cls)
        if name in section_hints:
            return section_hints[name]
    raise ConfigError(f"unknown configuration field '{name}'")  # pragma: no cover - get() raised


def _parse_value(name: str, hint: Any, value: Any) -> Any:
    """``value`` (a string from the command line, or a TOML/Python value) as the field's type."""
    args = typing.get_args(hint) if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union else ()
    optional = type(None) in args
    base = next((a for a in args if a is not type(None)), hint) if args else hint
    if isinstance(value, str):
        text = value.strip()
        if optional and text.lower() in _NONE:
            return None
        try:
            if base is bool:
                if text.lower() in _TRUE:
                    return True
                if text.lower() in _FALSE:
                    return False
                raise ValueError
            if base is int:
                return int(text)
            if base is float:
                return float(text)
            if typing.get_origin(base) is tuple:
                return tuple(s.strip() for s in text.split(";") if s.strip())
        except ValueError:
            kind = {bool: "true or false", int: "an integer", float: "a number"}.get(base, base)
            raise ConfigError(f"sweep value {name}={value!r} is not {kind}") from None
        return text
    if value is None:
        if not optional:
            raise ConfigError(f"sweep value {name}=None: the field cannot be omitted")
        return None
    if base is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if typing.get_origin(base) is tuple and isinstance(value, list):
        return tuple(value)
    return value


def sweep_grid(config: StudyConfig | None, grid: Mapping[str, Sequence[Any]]) -> list[tuple[dict, StudyConfig]]:
    """Every variant of ``config`` that ``grid`` asks for.

    Parameters
    ----------
    config : StudyConfig or None
        The base configuration (default ``StudyConfig()``).
    grid : mapping of str to sequence
        Field name -> the values it takes. Strings are parsed with the field's type.

    Returns
    -------
    list of (dict, StudyConfig)
        The cartesian product in the order given (the last name varies fastest): the parameters
        of each variant (parsed values) and its configuration.

    Raises
    ------
    ConfigError
        An empty grid, an unknown field, an empty or repeated list of values, or a value the
        configuration refuses; the message names the field.
    """
    config = StudyConfig() if config is None else config
    if not isinstance(config, StudyConfig):
        raise ConfigError(f"config must be a StudyConfig, got {type(config).__name__}")
    if not isinstance(grid, Mapping) or not grid:
        raise ConfigError("sweep: no parameters to vary (give --set NAME=V1,V2,... or a [sweep] table)")
    names, lists = [], []
    for name, values in grid.items():
        if not isinstance(name, str):
            raise ConfigError(f"sweep: field names must be text, got {name!r}")
        hint = _field_type(name)
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence):
            raise ConfigError(f"sweep: {name} must be a list of values, got {values!r}")
        if not values:
            raise ConfigError(f"sweep: {name} has no values")
        parsed = [_parse_value(name, hint, v) for v in values]
        seen = []
        for raw, v in zip(values, parsed, strict=True):
            if v in seen:
                raise ConfigError(f"sweep: {name} lists the value {raw!r} twice")
            seen.append(v)
            try:
                config.replace(**{name: v})
            except ConfigError as exc:
                raise ConfigError(f"sweep value {name}={raw!r}: {exc}") from None
        names.append(name)
        lists.append(parsed)
    variants = []
    for combo in itertools.product(*lists):
        params = dict(zip(names, combo, strict=True))
        try:
            variants.append((params, config.replace(**params)))
        except ConfigError as exc:
            raise ConfigError(f"sweep variant {_label(params)}: {exc}") from None
    return variants


def parse_sets(sets: Sequence[str]) -> dict[str, list[str]]:
    """The command line's ``--set NAME=V1,V2,...`` options as a grid of strings.

    Raises
    ------
    ConfigError
        A malformed option or a name given twice.
    """
    grid: dict[str, list[str]] = {}
    for item in sets:
        name, sep, values = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ConfigError(f"--set {item!r}: expected NAME=V1,V2,...")
        if name in grid:
            raise ConfigError(f"--set {name} is given twice")
        items = [v.strip() for v in values.split(",")]
        if any(v == "" for v in items):
            raise ConfigError(f"--set {item!r}: expected NAME=V1,V2,... with no empty value")
        grid[name] = items
    return grid


def read_sweep_table(path: str | os.PathLike) -> dict[str, list]:
    """The ``[sweep]`` table of a TOML study file as a grid ({} when there is none).

    Nested tables give dotted names (``[sweep.fixel] tip_radius = [...]`` is
    ``fixel.tip_radius``).
    """
    path = Path(path)
    table = read_toml(path).get("sweep", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [sweep] must be a table of lists")
    grid: dict[str, list] = {}

    def walk(prefix: str, t: dict) -> None:
        for key, value in t.items():
            name = f"{prefix}{key}"
            if isinstance(value, dict):
                walk(f"{name}.", value)
            elif isinstance(value, list):
                grid[name] = value
            else:
                raise ConfigError(f"{path}: sweep.{name} must be a list of values, got {value!r}")

    walk("", table)
    return grid


def _label(params: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={_show(v)}" for k, v in params.items())


def _key(value: Any) -> Any:
    """A parameter value as a dict key: None for a missing value (None or the NaN pandas makes)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    return value


def _show(value: Any) -> str:
    if _key(value) is None:
        return "none"
    if isinstance(value, tuple):
        return ";".join(map(str, value))
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _variant_stem(i: int, n: int, params: Mapping[str, Any]) -> str:
    width = max(2, len(str(n)))
    return f"v{i + 1:0{width}d}_" + "_".join(f"{k}={_show(v)}" for k, v in params.items())


# -- running ------------------------------------------------------------------------------------


def run_sweep(part: str | os.PathLike, grid: Mapping[str, Sequence[Any]], config: StudyConfig | None = None, *,
              out_dir: str | os.PathLike | None = None, workers: int | None = None, engine: Any = "local",
              scheduler: str | None = None, progress=None, task=study_task):
    """Study one part under every variant of ``grid``; the table for scripted analyses.

    Parameters
    ----------
    part : path
        The part file.
    grid : mapping of str to sequence
        Field name -> values (see :func:`sweep_grid`).
    config : StudyConfig, optional
        The base configuration.
    out_dir : path, optional
        Where the variants' study folders, ``sweep.csv`` and ``sweep.html`` go (resumable); None:
        a temporary folder, deleted afterwards (the ``report`` column is then empty).
    workers, engine, scheduler, progress, task
        As for :func:`fixturekit.batch.run_batch`.

    Returns
    -------
    pandas.DataFrame
        One row per variant, in grid order: ``variant`` (its folder name), one column per swept
        field (parsed values), then ``status``, ``error``, ``faces``, ``candidates``, ``layouts``,
        ``force_closure``, ``ranked``, ``best_p``, ``best_layout_id``, ``seconds``, ``cached``,
        ``report``.

    Raises
    ------
    ConfigError
        A bad grid or argument (see :func:`sweep_grid`).
    """
    if not isinstance(part, (str, os.PathLike)):
        raise ConfigError(f"part must be a file path, got {type(part).__name__}")
    variants = sweep_grid(config, grid)
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="fixturekit-sweep-") as tmp:
            table = _run(part, variants, Path(tmp), workers, engine, scheduler, progress, task)
        table["report"] = ""
        return table
    return _run(part, variants, Path(out_dir), workers, engine, scheduler, progress, task)


def _run(part, variants, out: Path, workers, engine, scheduler, progress, task):

    names = list(variants[0][0])
    jobs = []
    for i, (params, cfg) in enumerate(variants):
        stem = _variant_stem(i, len(variants), params)
        jobs.append(make_job(part, cfg.to_dict(), stem=stem, extra={"variant": stem, **params}))
    with ResultStore(out) as store:
        rows = run_on_engine(jobs, store, engine, workers, scheduler, task=task, progress=progress)
        for job, row in zip(jobs, rows, strict=True):
            row["variant"] = job.folder or job.stem
        columns = ["variant", *names, *[c for c in BATCH_COLUMNS if c not in ("part", "path")]]
        table = rows_frame([{**r, "part": "", "path": ""} for r in rows], [*columns, "part", "path"])[columns]
        base = variants[0][1]
        csv = table.copy()
        for name in names:  # a tuple-valued field is written as the command line takes it
            csv[name] = [_show(v) if isinstance(v, tuple) else v for v in csv[name]]
        atomic_write_text(out / "sweep.csv", csv.to_csv(index=False), tmp_dir=store.tmp_dir)
        atomic_write_text(out / "sweep.html", sweep_html(table, names, part=Path(part).name, out_dir=out,
                                                         base_config=base.to_dict()),
                          tmp_dir=store.tmp_dir)
    return table


def sweep_command(args) -> int:
    """``fixturekit sweep``: exit status 0 (all ok), 1 (some variants failed), 2 (bad arguments)."""
    from . import cli
    from .batch import check_engine_args

    check_engine_args(args)
    config = cli.config_from_args(args)
    grid: dict[str, list] = read_sweep_table(args.config) if getattr(args, "config", None) else {}
    grid.update(parse_sets(args.sets))
    variants = sweep_grid(config, grid)  # bad names and values fail here, before any work
    part = Path(args.part)
    if not part.is_file():
        raise PartError(f"{part}: no such file" if not part.exists() else f"{part}: is not a file")
    out = cli.out_dir(args.out)
    progress, close = cli_progress(len(variants))
    try:
        with progress_logging(progress):
            table = run_sweep(part, grid, config, out_dir=out, workers=args.workers, engine=args.engine,
                              scheduler=args.scheduler, progress=progress)
    finally:
        close()
    for r in table[table["status"] != "ok"].itertuples(index=False):
        log.warning("%s: %s", r.variant, r.error)
    log.info("sweep: %d variant(s), %d failed; %s", len(table), int((table["status"] != "ok").sum()),
             out / "sweep.html")
    return exit_status(table)


# -- sweep.html ---------------------------------------------------------------------------------

_CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#222}
h1{font-size:1.4em;margin:0 0 .3em} h2{font-size:1.15em;margin:1.4em 0 .4em}
table{border-collapse:collapse} th,td{border:1px solid #ccc;padding:.2em .5em;text-align:left}
th{background:#f2f2f2} td.num{text-align:right;font-variant-numeric:tabular-nums}
tr.failed td{background:#fdecea} .muted{color:#777}
.plots,.cards{display:flex;flex-wrap:wrap;gap:1em}
.card{border:1px solid #ccc;border-radius:4px;padding:.5em;min-width:260px}
.card h3{font-size:1em;margin:0 0 .3em} .card table{font-size:12px}
svg text{font:11px system-ui,sans-serif}
"""

_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2"]


def _is_num(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) and math.isfinite(v)


def _num(v: Any, spec: str) -> str:
    return format(float(v), spec) if _is_num(v) else ""


def _param_plot(table, name: str, others: list[str]) -> str:
    """Inline SVG: best p against one parameter, one line per combination of the others."""
    esc = html.escape
    W, H, L, R, T, B = 360, 220, 52, 12, 12, 40
    values = list(dict.fromkeys(_key(v) for v in table[name].tolist()))
    numeric = all(_is_num(v) for v in values) and len(values) > 1
    if numeric:
        lo, hi = min(values), max(values)
        xpos = {v: L + (W - L - R) * (v - lo) / (hi - lo) for v in values}
    else:
        xpos = {v: L + (W - L - R) * (i + 0.5) / len(values) for i, v in enumerate(values)}
    ps = [float(p) for p in table["best_p"] if _is_num(p)]
    if not ps:
        return (f'<figure><figcaption>best p against {esc(name)}</figcaption>'
                '<p class="muted">no variant has a ranked layout</p></figure>')
    ymax = max(ps) * 1.1 if max(ps) > 0 else 1.0
    ymin = 0.0

    def y(p: float) -> float:
        return T + (H - T - B) * (1 - (p - ymin) / (ymax - ymin))

    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" role="img" '
             f'aria-label="best p against {esc(name)}">',
             f'<line x1="{L}" y1="{H - B}" x2="{W - R}" y2="{H - B}" stroke="#444"/>',
             f'<line x1="{L}" y1="{T}" x2="{L}" y2="{H - B}" stroke="#444"/>']
    for k in range(5):
        p = ymin + (ymax - ymin) * k / 4
        parts.append(f'<line x1="{L - 4}" y1="{y(p):.1f}" x2="{L}" y2="{y(p):.1f}" stroke="#444"/>'
                     f'<text x="{L - 6}" y="{y(p) + 4:.1f}" text-anchor="end">{p:.3g}</text>')
    for v in values:
        parts.append(f'<text x="{xpos[v]:.1f}" y="{H - B + 15}" text-anchor="middle">{esc(_show(v))}</text>')
    parts.append(f'<text x="{(L + W - R) / 2:.0f}" y="{H - 6}" text-anchor="middle">{esc(name)}</text>')
    parts.append(f'<text x="12" y="{(T + H - B) / 2:.0f}" transform="rotate(-90 12 {(T + H - B) / 2:.0f})" '
                 'text-anchor="middle">best p</text>')
    groups = table.groupby(others, sort=False, dropna=False) if others else [((), table)]
    legend = []
    for g, (key, sub) in enumerate(groups):
        colour = _COLOURS[g % len(_COLOURS)]
        pts = [(xpos[_key(v)], y(float(p))) for v, p in zip(sub[name], sub["best_p"], strict=True) if _is_num(p)]
        if len(pts) > 1:
            path = " ".join(f"{a:.1f},{b:.1f}" for a, b in pts)
            parts.append(f'<polyline points="{path}" fill="none" stroke="{colour}" stroke-width="1.5"/>')
        for (a, b), (_, r) in zip(pts, sub[sub["best_p"].map(_is_num)].iterrows(), strict=True):
            parts.append(f'<circle cx="{a:.1f}" cy="{b:.1f}" r="3.5" fill="{colour}">'
                         f'<title>{esc(r["variant"])}: p = {float(r["best_p"]):.4g}</title></circle>')
        if others:
            key = key if isinstance(key, tuple) else (key,)
            legend.append(f'<span style="color:{colour}">&#9679;</span> '
                          + esc(", ".join(f"{o}={_show(k)}" for o, k in zip(others, key, strict=True))))
    parts.append("</svg>")
    caption = f"best p against {esc(name)}" + (" (one line per " + esc(", ".join(others)) + ")" if others else "")
    return (f'<figure><figcaption>{caption}</figcaption>{"".join(parts)}'
            f'<div class="muted">{"<br>".join(legend)}</div></figure>')


def _best_contacts(out_dir: Path | None, folder: str, layout_id: Any):
    if out_dir is None or layout_id is None or not _is_num(layout_id):
        return None
    path = out_dir / folder / "contacts.csv"
    if not path.is_file():
        return None
    import pandas as pd

    try:
        contacts = pd.read_csv(path)
    except (OSError, ValueError):
        return None
    if "layout_id" not in contacts:
        return None
    return contacts[contacts["layout_id"] == int(layout_id)]


def _layout_svg(contacts, bounds) -> str:
    """Two views (top: x-y, front: x-z) of the contacts with their inward normals."""
    (x0, y0, z0), (x1, y1, z1) = bounds
    size, pad = 110, 8
    span = max(x1 - x0, y1 - y0, z1 - z0, 1e-12)
    views = []
    for title, (a, b), (a0, b0) in (("top (x, y)", ("x", "y"), (x0, y0)), ("front (x, z)", ("x", "z"), (x0, z0))):
        items = [f'<rect x="0.5" y="0.5" width="{size - 1}" height="{size - 1}" fill="none" stroke="#ddd"/>']
        for r in contacts.itertuples(index=False):
            u = pad + (size - 2 * pad) * (getattr(r, a) - a0) / span
            v = size - pad - (size - 2 * pad) * (getattr(r, b) - b0) / span
            du, dv = 12 * getattr(r, "n" + a), -12 * getattr(r, "n" + b)
            items.append(f'<line x1="{u - du:.1f}" y1="{v - dv:.1f}" x2="{u:.1f}" y2="{v:.1f}" stroke="#d62728"/>'
                         f'<circle cx="{u:.1f}" cy="{v:.1f}" r="3" fill="#1f77b4"/>')
        views.append(f'<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{size + 14}">'
                     f'<text x="2" y="{size + 12}">{title}</text>{"".join(items)}</svg>')
    return "".join(views)


def sweep_html(table, names: Sequence[str], *, part: str, out_dir: Path | None = None,
               base_config: dict | None = None) -> str:
    """The sweep's page: best p against each parameter, the variants, the best layouts side by side.

    Self-contained (inline SVG and CSS), every user string escaped.
    """
    esc = html.escape
    names = list(names)
    plots = [_param_plot(table, n, [o for o in names if o != n]) for n in names]
    head = "".join(f"<th>{esc(n)}</th>" for n in names)
    rows = []
    for _, r in table.iterrows():
        variant = esc(r["variant"])
        if r["status"] == "ok" and r["report"]:
            variant = f'<a href="{esc(urllib.parse.quote(r["report"], safe="/=,+"))}">{variant}</a>'
        p = r["best_p"]
        sf = f"{1 / p:.3g}" if _is_num(p) and p > 0 else ""
        cells = "".join(f'<td>{esc(_show(r[n]))}</td>' for n in names)
        rows.append(f'<tr class="{esc(r["status"])}"><td>{variant}</td>{cells}<td>{esc(r["status"])}</td>'
                    f'<td class="num">{_num(p, ".4g")}</td><td class="num">{sf}</td>'
                    f'<td class="num">{_int(r["best_layout_id"])}</td>'
                    f'<td class="num">{_int(r["ranked"])}</td><td class="num">{_int(r["force_closure"])}</td>'
                    f'<td class="num">{_int(r["layouts"])}</td>'
                    f'<td class="num">{_num(r["seconds"], ".1f")}</td>'
                    f'<td>{esc(r["error"])}</td></tr>')
    # the best layouts, drawn at one common scale so that the cards compare
    best = [(r, _best_contacts(out_dir, r["variant"], r["best_layout_id"])) for _, r in table.iterrows()
            if r["status"] == "ok"]
    every = [c for _, c in best if c is not None and len(c)]
    cards = []
    if every:
        import pandas as pd

        allc = pd.concat(every)
        bounds = (tuple(allc[["x", "y", "z"]].min()), tuple(allc[["x", "y", "z"]].max()))
    for r, contacts in best:
        title = esc(_label({n: r[n] for n in names}))
        if contacts is None or not len(contacts):
            body = '<p class="muted">no accessible force-closure layout</p>' if not _is_num(r["best_p"]) else ""
        else:
            crow = "".join(
                f'<tr><td>{int(c.contact)}</td><td>{int(c.face_id)}</td><td class="num">{c.x:.4g}</td>'
                f'<td class="num">{c.y:.4g}</td><td class="num">{c.z:.4g}</td>'
                f'<td class="num">{_unit(c.nx)}, {_unit(c.ny)}, {_unit(c.nz)}</td></tr>'
                for c in contacts.itertuples(index=False))
            body = (_layout_svg(contacts, bounds) + '<table><tr><th>#</th><th>face</th><th>x</th><th>y</th>'
                    f'<th>z</th><th>inward normal</th></tr>{crow}</table>')
        p = r["best_p"]
        summary = (f'layout {int(r["best_layout_id"])}, p = {p:.4g}, safety factor {1 / p:.3g}'
                   if _is_num(p) and p > 0 else "")
        cards.append(f'<div class="card"><h3>{title}</h3><div>{summary}</div>{body}</div>')
    n_failed = int((table["status"] != "ok").sum())
    base = ""
    if base_config:
        base = ", ".join(f"{k} = {esc(str(base_config.get(k)))}" for k in ("units", "contacts", "mu", "cone_sides")
                         if k not in names)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>fixturekit sweep: {esc(part)}</title>
<style>{_CSS}</style></head><body>
<h1>fixturekit sweep: {esc(part)}</h1>
<p>{len(table)} variant(s) over {esc(", ".join(names))}; {len(table) - n_failed} ok, {n_failed} failed.
<span class="muted">{base}</span></p>
<h2>Best p against each parameter</h2>
<p class="muted">p is the stability index of the best accessible force-closure layout (smaller is
better; 1/p is the safety factor). Variants with no ranked layout are not drawn.</p>
<div class="plots">{"".join(plots)}</div>
<h2>Variants</h2>
<table><thead><tr><th>variant</th>{head}<th>status</th><th>best p</th><th>safety factor</th>
<th>best layout</th><th>ranked</th><th>force-closure</th><th>layouts</th><th>seconds</th><th>error</th></tr></thead>
<tbody>{"".join(rows)}</tbody></table>
<h2>Best layouts side by side</h2>
<p class="muted">Contacts of each variant's rank-1 layout, in the part's coordinates (one scale for
all cards); red strokes point along the inward normal.</p>
<div class="cards">{"".join(cards)}</div>
</body></html>
"""


def _unit(v: float) -> str:
    return f"{round(float(v), 3) + 0.0:.3f}"  # + 0.0: no "-0.000"


def _int(v: Any) -> str:
    return "" if not _is_num(v) else str(int(v))
