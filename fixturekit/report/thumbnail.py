"""A small static picture of a study's rank-1 fixture, made without a browser: the batch index's
thumbnail (``thumbnail.png`` in each report folder).

A software renderer of the meshes: the part (simplified above :data:`MAX_TRIANGLES`) and the
rank-1 layout's fixel bodies, or where the study built it the catalogue elements standing on the
plate (the plate itself left out: it would dwarf the part), coloured by role as in the 3-D view
(locators orange, clamps red), seen from the report's default camera direction, flat-shaded with
one light and drawn back to front (painter's algorithm) with Pillow's polygon filling.
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image, ImageDraw

from ..access import fixels
from .scene import CLAMP_RGBA, LOCATOR_RGBA, _cluster_vertices
from .style import THUMBNAIL_SIZE

__all__ = ["MAX_TRIANGLES", "THUMBNAIL_SIZE", "thumbnail_png"]

#: the part is simplified (vertex clustering) above this many triangles for the picture
MAX_TRIANGLES = 20_000

_PART_RGB = np.array([176, 190, 208])
_BACKGROUND = (255, 255, 255, 0)
#: the view: the report's camera orbit (-35 deg around z, 65 deg from the zenith)
_AZIMUTH, _POLAR = np.radians(-35.0), np.radians(65.0)


def _view() -> np.ndarray:
    """(3, 3) rows: screen right, screen up, towards the viewer (part coordinates, z up)."""
    toward = np.array([np.sin(_POLAR) * np.sin(_AZIMUTH), -np.sin(_POLAR) * np.cos(_AZIMUTH), np.cos(_POLAR)])
    right = np.cross([0.0, 0.0, 1.0], toward)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(toward, right), toward])


def _fixel_triangles(result) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The rank-1 layout's fixel bodies as (t, 3, 3) triangles, with an RGB per body."""
    layouts = result.layouts
    ranked = layouts[layouts["rank"] == 1]
    if ranked.empty:
        return [], []
    rows = result.contacts[result.contacts["layout_id"] == int(ranked["layout_id"].iloc[0])]
    points = rows[["x", "y", "z"]].to_numpy(float)
    normals = rows[["nx", "ny", "nz"]].to_numpy(float)
    roles = rows["role"].astype(str).str.lower().to_numpy() if "role" in rows else np.full(len(rows), "")
    body = fixels.fixel_solids(result.config.fixel).full
    tris, colours = [], []
    for pose, role in zip(fixels.fixel_transforms(points, normals), roles, strict=True):
        v = body.vertices @ pose[:3, :3].T + pose[:3, 3]
        tris.append(v[body.faces])
        colours.append(np.array((CLAMP_RGBA if role == "clamp" else LOCATOR_RGBA)[:3]))
    return tris, colours


def _built_triangles(built) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """A built fixture's element bodies as (t, 3, 3) triangles in plate coordinates, an RGB per body."""
    tris, colours = [], []
    for _, body, role in built.elements:
        v = body.vertices @ built.to_plate[:3, :3].T + built.to_plate[:3, 3]
        tris.append(v[np.asarray(body.faces)])
        colours.append(np.array((CLAMP_RGBA if role == "clamp" else LOCATOR_RGBA)[:3]))
    return tris, colours


def thumbnail_png(result, size: tuple[int, int] = THUMBNAIL_SIZE, *, built=None) -> bytes:
    """The PNG bytes of the study's rank-1 fixture (the part alone when nothing is ranked).

    Parameters
    ----------
    result : StudyResult
        Uses ``part.mesh``, ``config.fixel``, ``layouts`` (rank) and ``contacts``.
    size : (2,) int
        Width and height in pixels.
    built : BuiltFixture, optional
        Rank 1 as built (:func:`~fixturekit.report.scene.built_fixture`): its elements are drawn,
        and the part stands as on the plate, instead of the fixels.

    Returns
    -------
    bytes
        An RGBA PNG with a transparent background.
    """
    mesh = result.part.mesh
    vertices, faces = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    if len(faces) > MAX_TRIANGLES:
        vertices, faces, _ = _cluster_vertices(vertices, faces, np.zeros(len(faces), np.int64), MAX_TRIANGLES)
    if built is not None:  # as on the plate: its +z up
        vertices = vertices @ built.to_plate[:3, :3].T + built.to_plate[:3, 3]
    groups = [vertices[faces]]
    colours = [np.tile(_PART_RGB, (len(faces), 1))]
    fixel_tris, fixel_rgb = _fixel_triangles(result) if built is None else _built_triangles(built)
    groups += fixel_tris
    colours += [np.tile(c, (len(t), 1)) for t, c in zip(fixel_tris, fixel_rgb, strict=True)]
    tris = np.concatenate(groups)                                    # (T, 3, 3)
    rgb = np.concatenate(colours).astype(float)
    view = _view()
    screen = tris @ view.T                                            # (T, 3, 3): right, up, depth
    normal = np.cross(screen[:, 1] - screen[:, 0], screen[:, 2] - screen[:, 0])
    length = np.linalg.norm(normal, axis=1)
    keep = length > 0
    screen, rgb, normal, length = screen[keep], rgb[keep], normal[keep], length[keep]
    # one light from the upper left, behind the viewer; both sides lit (open or inward meshes)
    light = np.array([-0.35, 0.45, 0.82]) / np.linalg.norm([-0.35, 0.45, 0.82])
    shade = 0.35 + 0.65 * np.abs(normal @ light) / length
    rgb = np.clip(rgb * shade[:, None], 0, 255).astype(np.uint8)
    width, height = size
    lo, hi = screen[..., :2].reshape(-1, 2).min(axis=0), screen[..., :2].reshape(-1, 2).max(axis=0)
    scale = 0.92 * min(width / max(hi[0] - lo[0], 1e-12), height / max(hi[1] - lo[1], 1e-12))
    centre = (lo + hi) / 2
    xy = np.empty((*screen.shape[:2], 2))
    xy[..., 0] = width / 2 + (screen[..., 0] - centre[0]) * scale
    xy[..., 1] = height / 2 - (screen[..., 1] - centre[1]) * scale
    order = np.argsort(screen[..., 2].mean(axis=1), kind="stable")  # far first
    image = Image.new("RGBA", (width, height), _BACKGROUND)
    draw = ImageDraw.Draw(image)
    for i in order:
        colour = tuple(int(c) for c in rgb[i])
        draw.polygon([tuple(p) for p in xy[i]], fill=colour, outline=colour)
    out = io.BytesIO()
    image.save(out, format="PNG", optimize=True)
    return out.getvalue()
