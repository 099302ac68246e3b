"""What the shop builds from: the fixture table (fixture.csv), the bill of materials (bom.csv), the setup sheet.

Tables are computed here and written elsewhere; :func:`setup_html` returns a self-contained
HTML page (its CSS is ``setup.css`` next to this module, inlined) that prints on one A4 page:
a plan view and an elevation of the part on the plate as inline SVG, every element labelled with
its grid hole and height setting, the datum faces, the loading order and each clamp's force.
Lengths are mm in plate coordinates (hole A1 at the origin, z = 0 on the plate's top face),
forces N.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from importlib import resources

import numpy as np
import pandas as pd
import trimesh
from scipy.spatial import ConvexHull, QhullError

from .checks import BuildCheck, LoadingCheck
from .realise import Realisation, grid_label

__all__ = ["BOM_COLUMNS", "FIXTURE_COLUMNS", "bom_table", "clamp_order", "datum_groups", "datum_labels",
           "face_side", "fixture_table", "pins_in_holes", "setup_html"]

#: fixture.csv: one row per contact. hole_x, hole_y: the hole's centre; height: the element's
#: setting (the contact's height above the plate); reach: the contact's horizontal distance from
#: the hole's centre (mm, plate coordinates); then the hole's label, the direction from the hole
#: to the contact (angle, degrees from +x), the contact point, a clamp's force (N), a down clamp's
#: spindle (mm), a tilting side element's setting (tilt, degrees above horizontal), the status
FIXTURE_COLUMNS = {"contact": "int64", "role": "object", "element": "object", "hole_x": "float64",
                   "hole_y": "float64", "height": "float64", "reach": "float64", "hole": "object",
                   "angle": "float64", "x": "float64", "y": "float64", "z": "float64", "force": "float64",
                   "spindle": "float64", "tilt": "float64", "status": "object", "reason": "object"}
#: bom.csv: the plate first, then each element used, in catalogue order
BOM_COLUMNS = {"element": "object", "description": "object", "quantity": "int64"}

_DATUM_NAMES = ("primary", "secondary", "tertiary")
#: the datums' letters on the sheet (primary A, secondary B, tertiary C)
_DATUM_LETTERS = ("A", "B", "C")


def _check(realisation) -> None:
    if not isinstance(realisation, Realisation):
        raise TypeError(f"realisation must be a Realisation, got {type(realisation).__name__}")


def fixture_table(realisation: Realisation) -> pd.DataFrame:
    """fixture.csv: one row per contact, the columns of :data:`FIXTURE_COLUMNS`.

    Parameters
    ----------
    realisation : Realisation

    Returns
    -------
    DataFrame
        ``contact, role, element, hole_x, hole_y, height, reach`` (mm, plate coordinates; the hole
        on the grid) then ``hole`` ("C4"), ``angle`` (degrees), ``x, y, z`` (the contact, mm),
        ``force`` (a clamp's preload, N; NaN for locators), ``spindle`` (how far a down clamp's
        pad hangs below its arm, mm; 0 elsewhere), ``tilt`` (a tilting side element's push
        elevation above horizontal, degrees, negative pushing down; 0 elsewhere), ``status``,
        ``reason``.
    """
    _check(realisation)
    r = realisation
    df = pd.DataFrame({
        "contact": np.arange(len(r), dtype=np.int64), "role": r.roles, "element": r.element,
        "hole_x": r.hole_xy[:, 0], "hole_y": r.hole_xy[:, 1], "height": r.height, "reach": r.reach,
        "hole": r.labels, "angle": r.angle, "x": r.points[:, 0], "y": r.points[:, 1], "z": r.points[:, 2],
        "force": r.preload, "spindle": r.lift, "tilt": r.tilt, "status": r.contact_status, "reason": r.contact_reason,
    })
    return df.astype(FIXTURE_COLUMNS)


def bom_table(realisation: Realisation) -> pd.DataFrame:
    """bom.csv: ``element, description, quantity``: the plate, then each element used.

    Parameters
    ----------
    realisation : Realisation

    Returns
    -------
    DataFrame
        One row for the plate (quantity 1), then one per catalogue element the realisation uses,
        in catalogue order, with how many.
    """
    _check(realisation)
    plate = realisation.catalog.plate
    rows = [(plate.id, plate.description or f"Baseplate {plate.size[0]:g} x {plate.size[1]:g} x "
             f"{plate.thickness:g} mm, {plate.hole_diameter:g} mm holes on a {plate.pitch:g} mm grid", 1)]
    used = list(realisation.element)
    for e in realisation.catalog.elements:
        if used.count(e.id):
            rows.append((e.id, e.label, used.count(e.id)))
    return pd.DataFrame(rows, columns=list(BOM_COLUMNS)).astype(BOM_COLUMNS)


def _groups(realisation: Realisation, groups) -> np.ndarray:
    """The given datum groups (checked), else :func:`datum_groups`."""
    if groups is None:
        return datum_groups(realisation)
    groups = np.asarray(groups, dtype=np.int64)
    if groups.shape != (len(realisation),) or np.any((groups < -1) | (groups > 2)) \
            or np.any((groups == -1) != (np.asarray(realisation.roles) == "clamp")):
        raise ValueError(f"groups must hold {len(realisation)} datums (0, 1, 2 for locators, -1 for clamps)")
    return groups


def datum_groups(realisation: Realisation) -> np.ndarray:
    """(m,) int: 0, 1, 2 for the primary, secondary and tertiary locators, -1 for clamps.

    Locators pushing up are the primary; side locators are grouped by push direction (within 30
    degrees), the larger group the secondary, the next the tertiary (down locators and any further
    group count as tertiary). Two side locators alone are one datum: the V a round part is pushed
    into (:mod:`fixturekit.planning.schemes`).
    """
    _check(realisation)
    out = np.full(len(realisation), -1, dtype=np.int64)
    side: list[list[int]] = []
    elements = realisation.elements()
    # a side element pushes from its hole towards the contact; a pin along the contact's normal
    pushes = [np.degrees(np.arctan2(realisation.normals[i, 1], realisation.normals[i, 0]))
              if e is not None and e.pin else realisation.angle[i] for i, e in enumerate(elements)]
    for i, e in enumerate(elements):
        if e is None or realisation.roles[i] != "locator":
            continue
        if e.direction == "up":
            out[i] = 0
            continue
        if e.direction == "side":
            for group in side:
                diff = (pushes[i] - pushes[group[0]] + 180) % 360 - 180
                if abs(diff) <= 30:
                    group.append(i)
                    break
            else:
                side.append([i])
            continue
        out[i] = 2
    pins = [g for g in side if all(elements[i].pin for i in g)]
    stops = [g for g in side if g not in pins]
    if len(stops) == 2 and len(stops[0]) == len(stops[1]) == 1 and not (out == 2).any() and len(pins) <= 1:
        # two side stops alone are the V a round part is pushed into: one datum (a pin in a hole
        # besides is the tertiary that stops its spin)
        side = [stops[0] + stops[1], *pins]
    side.sort(key=lambda g: (-len(g), g[0]))
    for rank, group in enumerate(side):
        out[group] = min(rank + 1, 2)
    return out


def _mm(v: float) -> str:
    text = f"{v:.1f}"
    return "0.0" if text == "-0.0" else text


def _esc(text) -> str:
    return html.escape(str(text), quote=True)


def _hull(points2: np.ndarray) -> np.ndarray:
    """(k, 2) the convex hull of 2-D points, in order (the points themselves when degenerate)."""
    try:
        return points2[ConvexHull(points2).vertices]
    except (QhullError, ValueError):
        return points2


class _View:
    """Maps a window of plate coordinates (a, b) to SVG user units, b up."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, width: float, height: float, pad: float):
        self.lo, self.hi = lo, hi
        self.scale = min((width - 2 * pad) / (hi[0] - lo[0]), (height - 2 * pad) / (hi[1] - lo[1]))
        self.width = (hi[0] - lo[0]) * self.scale + 2 * pad
        self.height = (hi[1] - lo[1]) * self.scale + 2 * pad
        self.pad = pad

    def __call__(self, a, b) -> tuple[float, float]:
        return (self.pad + (a - self.lo[0]) * self.scale, self.height - self.pad - (b - self.lo[1]) * self.scale)

    def poly(self, pts: np.ndarray) -> str:
        return " ".join(f"{x:.1f},{y:.1f}" for x, y in (self(a, b) for a, b in pts))


def _window(part: trimesh.Trimesh, r: Realisation) -> tuple[np.ndarray, np.ndarray]:
    """The plan window: part and elements, snapped out to the grid, plus one pitch, within the plate."""
    plate = r.catalog.plate
    pts = [part.vertices[:, :2]]
    ok = r.hole_index[:, 0] >= 0
    if ok.any():
        pts.append(r.hole_xy[ok])
    allp = np.vstack(pts)
    p = plate.pitch
    lo = np.floor(allp.min(axis=0) / p) * p - p
    hi = np.ceil(allp.max(axis=0) / p) * p + p
    b = plate.bounds
    return np.maximum(lo, b[0, :2]), np.minimum(hi, b[1, :2])


_COLOURS = {"locator": "#1f5fa8", "clamp": "#c0392b"}
#: the plan's tag and label: width of one character of the label, and the height of a row (SVG units)
_CHAR, _ROW = 6.8, 18.0


def _free_row(placed: list, tx: float, ty: float, shift: float, chars: int, anchor: str) -> float:
    """A label's baseline row near ``ty`` whose box (the tag and the text) overlaps none placed so
    far; the box is added to ``placed``."""
    width = 10 + abs(shift) + chars * _CHAR

    def box(y: float) -> tuple[float, float, float, float]:
        x0, x1 = (tx - 9, tx - 9 + width) if anchor == "start" else (tx + 9 - width, tx + 9)
        return x0, y - _ROW / 2, x1, y + _ROW / 2

    def clear(b) -> bool:
        return all(b[2] <= q[0] or q[2] <= b[0] or b[3] <= q[1] or q[3] <= b[1] for q in placed)

    for k in range(12):  # ty, then a row below, a row above, two below, ...
        y = ty + _ROW * ((k + 1) // 2) * (1 if k % 2 else -1)
        if clear(box(y)):
            ty = y
            break
    placed.append(box(ty))
    return ty


def _plan_svg(part: trimesh.Trimesh, r: Realisation, groups: np.ndarray) -> str:
    lo, hi = _window(part, r)
    v = _View(lo, hi, 700.0, 430.0, 26.0)
    plate = r.catalog.plate
    index, xy = plate.holes()
    inside = np.all((xy >= lo) & (xy <= hi), axis=1)
    out = [f'<svg class="view" viewBox="0 0 {v.width:.0f} {v.height:.0f}" role="img" '
           'aria-label="Plan view of the part on the plate">']
    x0, y0 = v(lo[0], hi[1])
    out.append(f'<rect class="plate" x="{x0:.1f}" y="{y0:.1f}" width="{(hi[0] - lo[0]) * v.scale:.1f}" '
               f'height="{(hi[1] - lo[1]) * v.scale:.1f}"/>')
    hole_r = plate.hole_diameter / 2 * v.scale
    for a, b in xy[inside]:
        cx, cy = v(a, b)
        out.append(f'<circle class="hole" cx="{cx:.1f}" cy="{cy:.1f}" r="{hole_r:.1f}"/>')
    cols = sorted({int(i) for i in index[inside][:, 0]})
    rows = sorted({int(j) for j in index[inside][:, 1]})
    for i in cols:
        cx, _ = v(i * plate.pitch, lo[1])
        out.append(f'<text class="grid" x="{cx:.1f}" y="{v.height - 8:.1f}">{grid_label(i, 0)[:-1]}</text>')
        out.append(f'<text class="grid" x="{cx:.1f}" y="14">{grid_label(i, 0)[:-1]}</text>')
    for j in rows:
        _, cy = v(lo[0], j * plate.pitch)
        out.append(f'<text class="grid" x="10" y="{cy + 3:.1f}">{j + 1}</text>')
        out.append(f'<text class="grid" x="{v.width - 10:.1f}" y="{cy + 3:.1f}">{j + 1}</text>')
    outline = _hull(part.vertices[:, :2])
    out.append(f'<polygon class="part" points="{v.poly(outline)}"/>')
    centre = v(*outline.mean(axis=0))
    # labels avoid the posts and each other, and are drawn last, over every element
    placed: list[tuple[float, float, float, float]] = []   # boxes taken so far (x0, y0, x1, y1)
    for i, e in enumerate(r.elements()):
        if e is not None:
            hx, hy = v(*r.hole_xy[i])
            rad = e.diameter / 2 * v.scale
            placed.append((hx - rad, hy - rad, hx + rad, hy + rad))
    labels = []
    for i, e in enumerate(r.elements()):
        if e is None:
            continue
        colour = _COLOURS[r.roles[i]]
        hx, hy = v(*r.hole_xy[i])
        cx, cy = v(*r.points[i, :2])
        out.append(f'<circle class="post" cx="{hx:.1f}" cy="{hy:.1f}" r="{e.diameter / 2 * v.scale:.1f}" '
                   f'stroke="{colour}"/>')
        if r.reach[i] > 0:
            out.append(f'<line class="arm" x1="{hx:.1f}" y1="{hy:.1f}" x2="{cx:.1f}" y2="{cy:.1f}" '
                       f'stroke="{colour}" stroke-width="{max(e.arm_width * v.scale * 0.5, 2):.1f}"/>')
        out.append(f'<circle class="tip" cx="{cx:.1f}" cy="{cy:.1f}" r="{max(e.tip_radius * v.scale, 2.5):.1f}" '
                   f'fill="{colour}"/>')
        # the tag and label sit outside the post, away from the part's centre
        away = np.array([hx - centre[0], hy - centre[1]])
        away = away / np.linalg.norm(away) if np.linalg.norm(away) > 1e-9 else np.array([1.0, -1.0]) / np.sqrt(2)
        off = e.diameter / 2 * v.scale + 12
        tx, ty = hx + away[0] * off, hy + away[1] * off
        anchor = "start" if away[0] >= -0.3 else "end"
        shift = 11 if anchor == "start" else -11
        text = f"{r.labels[i]} · {_mm(r.height[i])} mm"
        ty = _free_row(placed, tx, ty, shift, len(text), anchor)
        labels.append(f'<circle class="tag" cx="{tx:.1f}" cy="{ty:.1f}" r="8" fill="{colour}"/>'
                      f'<text class="tagtext" x="{tx:.1f}" y="{ty + 3.6:.1f}">{i}</text>'
                      f'<text class="label" text-anchor="{anchor}" x="{tx + shift:.1f}" y="{ty + 4:.1f}">'
                      f'{_esc(text)}</text>')
    out += labels
    ax, ay = v(lo[0], lo[1])
    out.append(f'<g class="axes"><line x1="{ax + 30:.1f}" y1="{ay - 12:.1f}" x2="{ax + 62:.1f}" y2="{ay - 12:.1f}"/>'
               f'<line x1="{ax + 30:.1f}" y1="{ay - 12:.1f}" x2="{ax + 30:.1f}" y2="{ay - 44:.1f}"/>'
               f'<text x="{ax + 66:.1f}" y="{ay - 9:.1f}">x</text><text x="{ax + 27:.1f}" y="{ay - 48:.1f}">y</text></g>')
    out.append("</svg>")
    return "".join(out)


#: mm of the plate's thickness the elevation shows
_PLATE_SHOWN = 8.0
#: the elevation's numbered tags: their radius and the least distance between two tags' centres (SVG units)
_TAG_R, _TAG_GAP = 8.0, 19.0


def _spread(xs: np.ndarray, gap: float, lo: float, hi: float) -> np.ndarray:
    """Positions nearest ``xs`` (least squares) with at least ``gap`` between neighbours, kept within
    [lo, hi] where they fit; returned in the order of ``xs``.

    With q_k = p_k - gap k over the sorted wishes the spacing is q non-decreasing, so the nearest
    positions are the isotonic regression of the shifted wishes (pool adjacent violators).
    """
    order = np.argsort(xs, kind="stable")
    steps = gap * np.arange(len(xs))
    shifted = np.clip(np.asarray(xs, dtype=float)[order], lo, hi) - steps
    blocks: list[list[float]] = []              # [mean, count] of each pooled run
    for value in shifted:
        blocks.append([value, 1.0])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            (m1, n1), (m2, n2) = blocks.pop(-2), blocks.pop()
            blocks.append([(m1 * n1 + m2 * n2) / (n1 + n2), n1 + n2])
    placed = np.repeat([m for m, _ in blocks], [int(n) for _, n in blocks]) + steps
    placed = np.maximum(np.minimum(placed, hi - steps[::-1]), lo + steps)   # the edges
    result = np.empty_like(placed)
    result[order] = placed
    return result


def _elevation_svg(part: trimesh.Trimesh, r: Realisation) -> str:
    plate = r.catalog.plate
    pieces = [p for i in range(len(r)) for p in r.pieces(i)]
    # the window along x: the part and the elements' bodies, a margin either side, within the plate
    xs = np.concatenate([part.vertices[:, 0], *(p.vertices[:, 0] for p in pieces)])
    margin = plate.pitch / 5
    lo2 = np.array([max(xs.min() - margin, plate.bounds[0, 0])])
    hi2 = np.array([min(xs.max() + margin, plate.bounds[1, 0])])
    tops = [float(p.bounds[1, 2]) for p in pieces]
    ztop = max([float(part.bounds[1, 2]), *tops]) + 5.0
    # the plate cut below its top: its full thickness would only take height from the part
    zlow = -min(plate.thickness, _PLATE_SHOWN)
    width, height, pad = 700.0, 250.0, 22.0
    # a band above the drawing holds each contact's numbered tag, with a leader line to its contact
    # and a margin on the left the z figures
    band, left = 2 * _TAG_R + 14.0, 34.0
    v = _View(np.array([lo2[0], zlow]), np.array([hi2[0], ztop]), width - left, height - band, pad)
    out = [f'<svg class="view" viewBox="0 0 {v.width + left:.0f} {v.height + band:.0f}" role="img" '
           'aria-label="Elevation of the part on the plate, looking along +y">',
           f'<g transform="translate({left:.0f} {band:.0f})">']
    x0, y0 = v(lo2[0], 0.0)
    out.append(f'<rect class="plate" x="{x0:.1f}" y="{y0:.1f}" width="{(hi2[0] - lo2[0]) * v.scale:.1f}" '
               f'height="{-zlow * v.scale:.1f}"/>')
    # draw the far elements first, so the nearest (smallest y) are on top, as seen from -y
    order = sorted((i for i in range(len(r)) if r.element[i]), key=lambda i: -r.hole_xy[i, 1])
    out.append(f'<polygon class="part" points="{v.poly(_hull(part.vertices[:, [0, 2]]))}"/>')
    for i in order:
        colour = _COLOURS[r.roles[i]]
        for p in r.pieces(i):
            out.append(f'<polygon class="piece" fill="{colour}" points="{v.poly(_hull(p.vertices[:, [0, 2]]))}"/>')
    dims = []
    for z in (0.0, float(part.bounds[0, 2]), float(part.bounds[1, 2])):
        _, yz = v(lo2[0], z)
        out.append(f'<line class="zline" x1="{-left + 2:.1f}" y1="{yz:.1f}" x2="{v.width:.1f}" y2="{yz:.1f}"/>')
        dims.append(f'<text class="dim" x="2" y="{yz + band - 2:.1f}">z {_mm(z)}</text>')
    out.append("</g>")
    out += dims
    # the tags: one per element, above its contact, spread so that none overlaps another
    shown = [i for i in range(len(r)) if r.element[i]]
    if shown:
        at = np.array([v(r.points[i, 0], r.points[i, 2]) for i in shown]) + np.array([left, band])
        tx = _spread(at[:, 0], _TAG_GAP, left + _TAG_R, v.width + left - _TAG_R - 2)
        ty = _TAG_R + 2
        for i, (cx, cy), x in zip(shown, at, tx, strict=True):
            colour = _COLOURS[r.roles[i]]
            out.append(f'<polyline class="leader" stroke="{colour}" points="{x:.1f},{ty + _TAG_R:.1f} '
                       f'{x:.1f},{band - 4:.1f} {cx:.1f},{cy:.1f}"/>'
                       f'<circle class="dot" cx="{cx:.1f}" cy="{cy:.1f}" r="2.2" fill="{colour}"/>'
                       f'<circle class="tag" cx="{x:.1f}" cy="{ty:.1f}" r="{_TAG_R:.0f}" fill="{colour}"/>'
                       f'<text class="tagtext" x="{x:.1f}" y="{ty + 3.6:.1f}">{i}</text>')
    out.append("</svg>")
    return "".join(out)


def _loading_steps(r: Realisation, groups: np.ndarray, datums: Sequence[str] | None, in_hole=None) -> list[str]:
    """The loading order in words (HTML): rest, push to the side datums, then each clamp in
    :func:`clamp_order`, one numbered step each."""
    def names(idx) -> str:
        return ", ".join(f"{i} ({_esc(r.labels[i])})" for i in idx)

    labels = datum_labels(r, datums, groups, in_hole)
    steps = []
    verbs = ("Rest", "Push", "Push")
    for k in range(min(3, len(labels))):
        idx = np.flatnonzero(groups == k)
        letter, where = labels[k].split(": ", 1)
        onto = "on" if k == 0 else "against"
        if k == 2 and in_hole is not None and np.all(np.asarray(in_hole)[idx]):
            # the part, lowered with its hole over the pin, turns until the hole's wall meets it
            steps.append(f"Turn the part until datum <b>{_esc(letter)}</b>, {_esc(where)}, touches "
                         f"locator{'s' if len(idx) > 1 else ''} {names(idx)}; keep the part against A, B and C.")
            continue
        steps.append(f"{verbs[k]} datum <b>{_esc(letter)}</b>, {_esc(where)}, {onto} "
                     f"locator{'s' if len(idx) > 1 else ''} {names(idx)}"
                     f"{'; keep the part against A, B and C' if k == 2 else ''}.")
    tilted = [i for i in range(len(r)) if r.element[i] and r.tilt[i] != 0]
    if tilted:
        steps.insert(0, "Set the tilting heads before loading: " + "; ".join(
            f"{i} ({_esc(r.labels[i])}) {_tilt_words(r, i)}" for i in tilted) + ".")
    order = clamp_order(r)
    directions = {r.catalog.element(r.element[i]).direction for i in order}
    if "side" in directions and "down" in directions:
        steps.append("Clamp in this order: side clamps first, while the part can still slide onto its side "
                     "stops; down clamps last.")
    steps += [_clamp_step(r, groups, i) for i in order]
    return steps


def _tilt_words(r: Realisation, i: int) -> str:
    """How a tilting side element is set: "the head at 27° down, its pivot 41.2 mm above the plate"."""
    t = float(r.tilt[i])
    pivot = float(r.height[i] - r.reach[i] * np.tan(np.radians(t)))
    head = "the head level" if abs(t) < 0.5 else f"the head at {abs(t):.0f}° {'down' if t < 0 else 'up'}"
    return f"{head}, its pivot {_mm(pivot)} mm above the plate"


def _tilt_cell(r: Realisation, i: int) -> str:
    """The elements table's note on a tilted head (" head 27° down"; "" for others)."""
    t = float(r.tilt[i])
    if t == 0:
        return ""
    return ", head level" if abs(t) < 0.5 else f", head {abs(t):.0f}° {'down' if t < 0 else 'up'}"


def _clamp_step(r: Realisation, groups: np.ndarray, i: int) -> str:
    """One clamp's step: which clamp (hole, id), the force it must hold, its rating, what the operator sets."""
    e = r.catalog.element(r.element[i])
    return (f'<span class="clamp" data-contact="{i}">Close clamp {i}, <b>{_esc(e.id)} at {_esc(r.labels[i])}</b>'
            f"{_presses(r, groups, i)}: holds with <b>{r.preload[i]:.0f} N</b> (rated {e.force_max:.0f} N"
            f"{'; the load cases need no force from it: close it to keep the part seated' if r.preload[i] < 0.5 else ''}). "
            f"{_operation(r, i)}</span>")


#: how a clamp's force is set, by the kind of clamp its description or id names (first match)
_OPERATIONS = (
    ("push", "push clamps are set by the spindle: set the pad to touch {at}, then close"),
    ("toggle", "toggle clamps are set by the spindle's pad height: set the pad to touch {at}, then close"),
    ("swing", "swing clamps are set by the supply pressure: set it for {force} N (the clamp's chart), "
              "the pad to touch {at}, then close"),
    ("strap", "strap clamps are set by the nut: set the pad to touch {at}, then tighten to the chart's torque "
              "for {force} N"),
    ("screw", "screw clamps are set by the screw: bring the pad to touch {at}, then tighten to the chart's "
              "torque for {force} N"),
)


def _operation(r: Realisation, i: int) -> str:
    """What the operator does to set clamp ``i`` (a sentence, capitalised)."""
    e = r.catalog.element(r.element[i])
    if e.direction == "side":
        at = f"{_mm(r.reach[i])} mm from the hole's centre at {_mm(r.height[i])} mm"
        if r.tilt[i] != 0:
            at += f", {_tilt_words(r, i)}"
    else:
        at = f"at {_mm(r.height[i])} mm"
        if r.lift[i] > 0:                  # the arm raised over a wall: the pad hangs on its spindle
            at += f", the arm {_mm(r.lift[i])} mm above the pad (its spindle out that far)"
    words = f"{e.description} {e.id}".lower()
    for key, text in _OPERATIONS:
        if key in words:
            sentence = text.format(at=at, force=f"{r.preload[i]:.0f}")
            break
    else:
        sentence = f"set the pad to touch {at}, then close it to at least {r.preload[i]:.0f} N"
    return sentence[0].upper() + sentence[1:] + "."


def face_side(outward) -> str:
    """Where a face is in the set-up, in a shop's words, from its outward normal (plate coordinates).

    Parameters
    ----------
    outward : (3,) float
        The face's outward normal in plate coordinates (+z up).

    Returns
    -------
    str
        "the underside" or "the top face" (within 20° of vertical); "the −x side face" (within 20° of
        horizontal and 10° of a grid axis); "the side face facing 120° from +x"; else a sloped
        face: "the face sloping down towards −y".
    """
    n = np.asarray(outward, dtype=float)
    n = n / np.linalg.norm(n)
    tilt = np.degrees(np.arcsin(np.clip(n[2], -1.0, 1.0)))   # + up, - down
    if abs(tilt) >= 70.0:
        return "the underside" if tilt < 0 else "the top face"
    a = np.degrees(np.arctan2(n[1], n[0]))
    towards = f"{a:.0f}° from +x"
    for name, axis in (("+x", 0.0), ("+y", 90.0), ("−x", 180.0), ("−y", -90.0)):
        if abs((a - axis + 180) % 360 - 180) <= 10:
            towards = name
            break
    if abs(tilt) <= 20.0:
        return f"the {towards} side face" if towards[0] in "+−" else f"the side face facing {towards}"
    return f"the face sloping {'down' if tilt < 0 else 'up'} towards {towards}"


def pins_in_holes(realisation: Realisation, part_mesh: trimesh.Trimesh) -> np.ndarray:
    """(m,) whether each contact is a pin's in a hole of the part: the pin's axis, at the contact's
    height, has the part all round it (rays in eight horizontal directions meet it)."""
    _check(realisation)
    r = realisation
    out = np.zeros(len(r), dtype=bool)
    idx = [i for i, e in enumerate(r.elements()) if e is not None and e.pin]
    if not idx:
        return out
    a = np.arange(8) * np.pi / 4
    rays = np.column_stack([np.cos(a), np.sin(a), np.zeros(8)])
    for i in idx:
        n = np.array([r.normals[i, 0], r.normals[i, 1], 0.0])
        axis = r.points[i] - r.catalog.element(r.element[i]).tip_radius * n / max(np.linalg.norm(n), 1e-12)
        out[i] = bool(np.all(part_mesh.ray.intersects_any(np.repeat(axis[None], 8, axis=0), rays)))
    return out


def datum_labels(realisation: Realisation, datums: Sequence[str] | None = None, groups=None,
                 in_hole=None) -> list[str]:
    """Each datum as the operator finds it: "A: the underside (face 2)", "B: the −x side face (face 0)".

    Parameters
    ----------
    realisation : Realisation
    datums : sequence of str, optional
        The primary, secondary and tertiary datum faces' names in the study ("face 2"), kept in brackets.
    groups : (m,) int, optional
        Each contact's datum, as :func:`setup_html` takes it.
    in_hole : (m,) bool, optional
        :func:`pins_in_holes`: a datum of pins in the part's holes is "the wall of a hole".

    Returns
    -------
    list of str
        One per datum whose locators are realised (:func:`datum_groups`), in order A, B, C: the
        letter, the side its locators' mean outward normal (plate coordinates) names
        (:func:`face_side`), and the given name.
    """
    _check(realisation)
    groups = _groups(realisation, groups)
    out = []
    for k, letter in enumerate(_DATUM_LETTERS):
        if not (groups == k).any():
            break
        normals = realisation.normals[groups == k]
        side = face_side(-normals.mean(axis=0))
        vee = k == 1 and len(normals) == 2 and all(
            e is not None and e.direction == "side" for e in np.asarray(realisation.elements(), dtype=object)[groups == k])
        if vee and float(normals[0] @ normals[1]) < 0.5:
            # two stops 60 degrees and more apart: the V a round part is pushed into
            on = side[4:-10] if side.startswith("the ") and side.endswith(" side face") else ""
            side = "the round side, in a V" + (f" on its {on} side" if on else "")
        if in_hole is not None and np.all(np.asarray(in_hole)[groups == k]):
            side = "the wall of a hole, on a pin" if len(normals) == 1 else "the walls of holes, on pins"
        name = str(datums[k]).strip() if datums and k < len(datums) else ""
        out.append(f"{letter}: {side}" + (f" ({name})" if name else ""))
    return out


def _presses(r: Realisation, groups: np.ndarray, i: int) -> str:
    """", onto A": the datum a clamp presses the part onto or against ("" if none)."""
    best, word = np.cos(np.radians(30)), ""
    for k in range(len(_DATUM_NAMES)):
        if not (groups == k).any():
            continue
        # a clamp pushing along the inward normal opposite to the datum's locators presses onto them
        against = -r.normals[groups == k].mean(axis=0)
        cos = float(r.normals[i] @ against / np.linalg.norm(against))
        if cos >= best:
            best, word = cos, f", {'onto' if k == 0 else 'against'} {_DATUM_LETTERS[k]}"
    return word


def clamp_order(realisation: Realisation) -> list[int]:
    """The contacts of the realised clamps in the order the operator closes them.

    Side clamps first (pushing the part onto its secondary and tertiary locators while it can still
    slide), then clamps pushing up, then down clamps (once a down clamp presses the part onto the
    primary locators, friction holds it where it is); within each, in contact order.

    Returns
    -------
    list of int
        Contact indices, every realised clamp once.
    """
    _check(realisation)
    r = realisation
    rank = {"side": 0, "up": 1, "down": 2}
    clamps = [i for i in range(len(r)) if r.roles[i] == "clamp" and r.element[i]]
    return sorted(clamps, key=lambda i: (rank[r.catalog.element(r.element[i]).direction], i))


def _scheme(groups: np.ndarray) -> str:
    """"3-2-1 + 3 clamps": locators per datum, then the clamps."""
    counts = [int((groups == k).sum()) for k in range(3)]
    clamps = int((groups == -1).sum())
    return "-".join(str(c) for c in counts if c) + (f" + {clamps} clamp{'s' if clamps != 1 else ''}" if clamps else "")


def _css() -> str:
    return resources.files(__package__).joinpath("setup.css").read_text(encoding="utf-8")


def setup_html(part_mesh: trimesh.Trimesh, realisation: Realisation, *, part_name: str = "part",
               datums: Sequence[str] | None = None, build: BuildCheck | None = None,
               loading: LoadingCheck | None = None, setup_note: str = "", groups=None) -> str:
    """The printable setup sheet: one A4 page of self-contained HTML (inline CSS and SVG, no scripts).

    Why one long function: it lays out one page whose sections (views, elements, datums, loading
    order, checks) read the same realisation and labels in page order.

    Parameters
    ----------
    part_mesh : trimesh.Trimesh
        The part at its seat, plate coordinates (mm).
    realisation : Realisation
    part_name : str
        What the title calls the part.
    datums : sequence of str, optional
        The primary, secondary and tertiary datum faces' names (for example the study's face ids,
        "face 3"); the sheet names them in the loading order.
    build, loading : BuildCheck, LoadingCheck, optional
        Results of :func:`~fixturekit.hardware.checks.check_realised` and
        :func:`~fixturekit.hardware.checks.loading_check`, shown in the checks line.
    setup_note : str
        A sentence on the set-up pose (e.g. "resting on face 3, +z up").
    groups : (m,) int, optional
        Each contact's datum (0, 1, 2; -1 for clamps) where the layout's scheme says it (a study's
        3-2-1 lists its locators primary first); else :func:`datum_groups` reads it off the
        elements.

    Returns
    -------
    str
        The page.
    """
    _check(realisation)
    if not isinstance(part_mesh, trimesh.Trimesh):
        raise TypeError(f"part_mesh must be a trimesh.Trimesh, got {type(part_mesh).__name__}")
    r = realisation
    groups = _groups(r, groups)
    in_hole = pins_in_holes(r, part_mesh)
    plate = r.catalog.plate
    rows = []
    role_words = {0: "A primary", 1: "B secondary", 2: "C tertiary", -1: "clamp"}
    for i, e in enumerate(r.elements()):
        if e is None:
            rows.append(f'<tr class="bad"><td>{i}</td><td>{_esc(r.roles[i])}</td>'
                        f'<td colspan="6">{_esc(r.contact_reason[i])}</td></tr>')
            continue
        force = f"{r.preload[i]:.0f} N" if r.roles[i] == "clamp" else "–"
        rows.append(f"<tr><td>{i}</td><td>{role_words[int(groups[i])]}</td><td>{_esc(e.id)}</td>"
                    f"<td><b>{_esc(r.labels[i])}</b></td><td>{_mm(r.height[i])} mm</td>"
                    f"<td>{_mm(r.reach[i])} mm</td><td>{_mm(r.angle[i])}°{_tilt_cell(r, i)}</td>"
                    f"<td>{force}</td></tr>")
    bom = bom_table(r)
    bom_rows = "".join(f"<tr><td>{int(q)}</td><td>{_esc(el)}</td><td>{_esc(d)}</td></tr>"
                       for el, d, q in bom.itertuples(index=False))
    steps = "".join(f"<li>{s}</li>" for s in _loading_steps(r, groups, datums, in_hole))
    datum_text = "<br>".join(f"<b>{_esc(d)}</b>" for d in datum_labels(r, datums, groups, in_hole)) or "as the locators give them"
    checks = []
    if build is not None:
        checks.append("elements clear the part, the plate and each other" if build.status == "OK"
                      else f"<span class='warn'>{_esc(build.reason)}</span>")
    if loading is not None:
        slid = [] if loading.slide is None else [i for i in range(len(r)) if loading.slide[i] > 0]
        beside = ("" if not slid else f" (lowered {_mm(max(loading.slide[i] for i in slid))} mm back from locator"
                  f"{'s' if len(slid) > 1 else ''} {', '.join(map(str, slid))}, then pushed onto "
                  f"{'them' if len(slid) > 1 else 'it'})")
        checks.append(f"with the clamps open, the part lowers onto its locators from {loading.lift:.0f} mm above "
                      f"its seat without touching an element{beside}" if loading.status == "OK"
                      else f"<span class='warn'>{_esc(loading.reason)}</span>")
    status = ("Buildable" if r.buildable else f"<span class='warn'>Not buildable: {_esc(r.reason)}</span>")
    total = np.nansum(r.preload[r.roles == "clamp"]) if (r.roles == "clamp").any() else 0.0
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; style-src 'unsafe-inline'; img-src data:">
<title>Setup sheet: {_esc(part_name)}</title>
<style>{_css()}</style></head>
<body><main class="sheet">
<header><div><h1>Setup sheet <span>{_esc(part_name)}</span></h1>
<p class="sub">{_esc(plate.id)} · {plate.size[0]:g} × {plate.size[1]:g} × {plate.thickness:g} mm plate, Ø{plate.hole_diameter:g} mm holes on a {plate.pitch:g} mm grid · catalogue {_esc(r.catalog.source)}</p></div>
<div class="status">{status}<br><small>{_scheme(groups)} · {len(r)} elements<br>clamps {total:.0f} N in total</small></div></header>
<section class="views"><figure><figcaption>Plan (from above) · hole A1 at x = 0, y = 0 · labels: hole · height setting</figcaption>{_plan_svg(part_mesh, r, groups)}</figure>
<figure><figcaption>Elevation (from −y) · z = 0 on the plate's top face</figcaption>{_elevation_svg(part_mesh, r)}</figure></section>
<section class="cols"><div>
<h2>Elements</h2><table class="els"><thead><tr><th>#</th><th>datum</th><th>element</th><th>hole</th><th>height</th><th>reach</th><th>angle</th><th>force</th></tr></thead><tbody>{"".join(rows)}</tbody></table>
<h2>Bill of materials</h2><table class="bom"><thead><tr><th>qty</th><th>element</th><th>description</th></tr></thead><tbody>{bom_rows}</tbody></table>
<h2>Checks</h2><p>{" · ".join(checks) or "not run"}</p>
</div><div>
<h2>Datum faces</h2><p>{datum_text}{('<br><small>' + _esc(setup_note) + '</small>') if setup_note else ""}</p>
<h2>Loading order</h2><ol class="steps"><li>Fit each element in its hole and set its height (table), tip towards the part.</li>{steps}</ol>
</div></section>
<footer>Lengths in mm, plate coordinates (x along columns A, B, …; y along rows 1, 2, …; z up from the plate's top face); angles in degrees from +x; forces in N. Element figures are the catalogue's nominal values.</footer>
</main></body></html>
"""
