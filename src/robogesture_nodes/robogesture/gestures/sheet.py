"""Contact sheet of the gesture library: one labelled frame per class at its key pose."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robogesture.gestures.generator import GestureError, GestureGenerator

# an upper-body view from the front, 35 deg to the robot's left (free camera, world frame)
SHEET_CAMERA = {"lookat": (0.12, 0.0, 1.1), "distance": 1.15, "azimuth": 215.0, "elevation": -10.0}


def render_sheet(
    gen: GestureGenerator,
    out: str | Path,
    names: list[str] | None = None,
    tile: int = 240,
    columns: int = 12,
    progress: bool = False,
) -> tuple[Path, dict[str, str]]:
    """Render the key pose of every class (or ``names``) into one PNG grid.

    Returns the PNG path and {class: error} for classes that could not be posed (drawn as a red
    tile with the error, never silently left out).
    """
    from robogesture.sim.render import Renderer, draw_label, save_png

    names = names or gen.lib.names
    errors: dict[str, str] = {}
    tiles = []
    items = names
    if progress:
        from tqdm import tqdm

        items = tqdm(names, desc="contact sheet", unit="class")
    with Renderer(tile, tile, camera=SHEET_CAMERA, cfg=gen.cfg) as r:
        for name in items:
            cls = gen.lib[name]
            try:
                q = gen.key_pose(name)
                img = r.render_pose(q)
            except GestureError as exc:
                errors[name] = str(exc)
                img = np.full((tile, tile, 3), (120, 20, 20), dtype=np.uint8)
            tiles.append(draw_label(img, f"{cls.id} {name}"))
    columns = max(1, min(columns, len(tiles)))
    rows = -(-len(tiles) // columns)
    blank = np.full((tile, tile, 3), 255, dtype=np.uint8)
    tiles += [blank] * (rows * columns - len(tiles))
    grid = np.concatenate([np.concatenate(tiles[r * columns : (r + 1) * columns], axis=1) for r in range(rows)], axis=0)
    return save_png(grid, out), errors
