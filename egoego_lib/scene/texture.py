"""Non-repeating procedural textures and the texture atlas they are packed into.

Every surface of a procedural scene gets its own atlas cell filled with its own random texture:
multi-octave value noise mapped through a random palette, plus random rectangles, discs and lines
("posters", stains, planks). Nothing repeats, so feature matching, optical flow and SLAM never see
two identical patches (tiled textures make SLAM jump between copies). Cells are sized by the
surface's metric size times a texel density (texels per metre), and packed into one square atlas
by a shelf packer with a gutter against bleeding at lower mip levels.

All randomness comes from a ``numpy.random.Generator``; cv2 is used only for deterministic resizes
and drawing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

Material = Literal["floor", "wall", "ceiling", "wood", "fabric", "painted"]
MATERIALS: tuple[Material, ...] = ("floor", "wall", "ceiling", "wood", "fabric", "painted")


def value_noise(rng: np.random.Generator, height: int, width: int, base: float, octaves: int) -> np.ndarray:
    """(H, W) float32 noise in [0, 1]: sum of ``octaves`` bicubic-upsampled random grids.

    ``base`` is the size in texels of the coarsest grid cell; each octave halves it and halves the
    amplitude.
    """
    out = np.zeros((height, width), np.float32)
    total = 0.0
    cell = float(base)
    amp = 1.0
    for _ in range(octaves):
        gh, gw = max(2, int(np.ceil(height / cell)) + 1), max(2, int(np.ceil(width / cell)) + 1)
        grid = rng.random((gh, gw), dtype=np.float32)
        up = cv2.resize(
            grid, (int((gw - 1) * cell) + 1, int((gh - 1) * cell) + 1), interpolation=cv2.INTER_CUBIC
        )
        out += amp * up[:height, :width]
        total += amp
        amp *= 0.55
        cell = max(cell / 2.0, 1.0)
    out /= total
    lo, hi = float(out.min()), float(out.max())
    return (out - lo) / max(hi - lo, 1e-6)


def _palette(rng: np.random.Generator, material: Material) -> np.ndarray:
    """(3, 3) float RGB colours in [0, 1] for one surface."""
    hue = rng.random() * 180.0
    sat, val = {
        "floor": (rng.uniform(0.15, 0.6), rng.uniform(0.35, 0.8)),
        "wall": (rng.uniform(0.05, 0.45), rng.uniform(0.55, 0.9)),
        "ceiling": (rng.uniform(0.0, 0.2), rng.uniform(0.7, 0.95)),
        "wood": (rng.uniform(0.35, 0.75), rng.uniform(0.3, 0.7)),
        "fabric": (rng.uniform(0.3, 0.9), rng.uniform(0.3, 0.85)),
        "painted": (rng.uniform(0.2, 0.9), rng.uniform(0.4, 0.95)),
    }[material]
    if material == "wood":
        hue = rng.uniform(8.0, 25.0)
    hsv = np.array(
        [
            [hue, sat * 255, val * 255],
            [
                (hue + rng.uniform(-25, 25)) % 180,
                sat * 255 * rng.uniform(0.5, 1.2),
                val * 255 * rng.uniform(0.55, 0.9),
            ],
            [rng.random() * 180.0, rng.uniform(0.3, 1.0) * 255, rng.uniform(0.2, 1.0) * 255],
        ]
    )
    hsv = np.clip(hsv, 0, 255).astype(np.uint8)[None]
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0].astype(np.float32) / 255.0


def procedural_texture(
    rng: np.random.Generator,
    height: int,
    width: int,
    material: Material,
    texels_per_metre: float,
    plain: bool = False,
) -> np.ndarray:
    """One surface's texture, (H, W, 3) uint8, unique to ``rng``'s state. ``plain``: a painted surface, one
    colour with a faint unevenness and a tenth of the shapes (most real walls and ceilings: little for a
    tracker to hold on to)."""
    if height < 1 or width < 1:
        raise ValueError(f"texture size must be positive, got {height}x{width}")
    pal = _palette(rng, material)
    if plain:
        faint = value_noise(rng, height, width, max(2.0, 0.1 * texels_per_metre), 3)
        img = pal[0] * (1.0 + 0.04 * (faint[..., None] - 0.5))
        img = np.clip(img * 255.0, 0, 255).astype(np.uint8)
        _draw_shapes(rng, img, material, texels_per_metre, density_scale=0.1)
        return img
    octaves = max(2, int(np.log2(max(height, width) / 2.0)))
    base = max(4.0, 0.6 * texels_per_metre) if material != "fabric" else max(4.0, 0.2 * texels_per_metre)
    n1 = value_noise(rng, height, width, base, octaves)
    n2 = value_noise(rng, height, width, max(2.0, base / 8), max(2, octaves - 3))
    if material in ("wood", "floor") and rng.random() < 0.7:
        # grain: noise stretched along one axis
        grain = value_noise(rng, height, max(2, width // 12), max(2.0, base / 6), 4)
        grain = cv2.resize(grain, (width, height), interpolation=cv2.INTER_LINEAR)
        n1 = 0.5 * n1 + 0.5 * grain
    img = pal[0] * (1 - n1[..., None]) + pal[1] * n1[..., None]
    img += (n2[..., None] - 0.5) * rng.uniform(0.15, 0.35)
    img = np.clip(img * 255.0, 0, 255).astype(np.uint8)
    _draw_shapes(rng, img, material, texels_per_metre)
    return img


def _draw_shapes(
    rng: np.random.Generator, img: np.ndarray, material: Material, tpm: float, density_scale: float = 1.0
) -> None:
    """Random rectangles, discs, lines and polygons drawn in place, sized in metres.

    Their number grows with the surface's area, so a big wall is not one big pattern.
    """
    h, w = img.shape[:2]
    area_m2 = (h / tpm) * (w / tpm)
    density = {"floor": 0.8, "wall": 1.5, "ceiling": 0.4, "wood": 0.8, "fabric": 0.6, "painted": 2.0}[
        material
    ]
    n = int(rng.poisson(density_scale * (density * area_m2 + 1.5)))
    for _ in range(n):
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        kind = rng.integers(0, 4)
        x0, y0 = int(rng.integers(0, w)), int(rng.integers(0, h))
        size = int(max(2, rng.uniform(0.04, 0.45) * tpm))
        thick = int(max(1, rng.uniform(0.003, 0.02) * tpm))
        if kind == 0:
            cv2.rectangle(img, (x0, y0), (x0 + size, y0 + int(size * rng.uniform(0.3, 1.5))), colour, -1)
        elif kind == 1:
            cv2.circle(img, (x0, y0), max(1, size // 2), colour, -1 if rng.random() < 0.6 else thick)
        elif kind == 2:
            ang = rng.uniform(0, np.pi)
            x1, y1 = int(x0 + size * 2 * np.cos(ang)), int(y0 + size * 2 * np.sin(ang))
            cv2.line(img, (x0, y0), (x1, y1), colour, thick)
        else:
            pts = rng.integers(-size, size, (int(rng.integers(3, 7)), 2)) + np.array([x0, y0])
            cv2.fillPoly(img, [pts.astype(np.int32)], colour)


@dataclass(frozen=True)
class AtlasCell:
    """Where one surface's texture lives in the atlas (texels; row 0 = top of the image)."""

    x: int
    y: int
    width: int
    height: int

    def uv(self, s: np.ndarray, t: np.ndarray, atlas_size: int) -> np.ndarray:
        """Atlas texture coordinates for cell-relative coordinates ``s, t`` in [0, 1].

        ``u = x / size``, ``v = row / size``: the atlas array is uploaded row 0 first, so
        ``v`` indexes rows directly. Half a texel is kept clear of the cell border.
        """
        s = np.clip(np.asarray(s, np.float64), 0.0, 1.0)
        t = np.clip(np.asarray(t, np.float64), 0.0, 1.0)
        u = (self.x + 0.5 + s * (self.width - 1)) / atlas_size
        v = (self.y + 0.5 + t * (self.height - 1)) / atlas_size
        return np.stack([u, v], axis=-1)


def pack_shelves(sizes: np.ndarray, atlas_size: int, gutter: int) -> list[AtlasCell] | None:
    """Shelf-pack (width, height) rectangles into a square; None if they do not fit."""
    order = np.argsort(-sizes[:, 1], kind="stable")
    cells: list[AtlasCell | None] = [None] * len(sizes)
    x = y = shelf_h = 0
    for i in order:
        w, h = int(sizes[i, 0]), int(sizes[i, 1])
        if w + gutter > atlas_size or h + gutter > atlas_size:
            return None
        if x + w + gutter > atlas_size:
            x, y, shelf_h = 0, y + shelf_h, 0
        if y + h + gutter > atlas_size:
            return None
        cells[i] = AtlasCell(x + gutter // 2, y + gutter // 2, w, h)
        x += w + gutter
        shelf_h = max(shelf_h, h + gutter)
    return [c for c in cells if c is not None]


@dataclass(frozen=True, eq=False)
class Atlas:
    image: np.ndarray
    """(S, S, 3) uint8 atlas."""
    cells: list[AtlasCell]
    texels_per_metre: float
    """Density actually used (lowered from the requested one until everything fits)."""

    @property
    def size(self) -> int:
        return int(self.image.shape[0])


def build_atlas(
    rng: np.random.Generator,
    extents_m: np.ndarray,
    materials: list[Material],
    atlas_size: int = 2048,
    texels_per_metre: float = 160.0,
    min_cell: int = 8,
    gutter: int = 4,
    plain_walls: float = 0.0,
) -> Atlas:
    """One unique texture per surface of metric size ``extents_m[i] = (width, height)``; a share
    ``plain_walls`` of the walls and ceilings is painted plain (``procedural_texture(plain=True)``).

    The density starts at ``texels_per_metre`` and is lowered by 10 % steps until all cells fit.
    """
    extents_m = np.asarray(extents_m, dtype=np.float64).reshape(-1, 2)
    if len(extents_m) != len(materials):
        raise ValueError(f"{len(extents_m)} surfaces but {len(materials)} materials")
    tpm = float(texels_per_metre)
    for _ in range(60):
        sizes = np.clip(np.ceil(extents_m * tpm), min_cell, atlas_size - gutter).astype(np.int64)
        cells = pack_shelves(sizes, atlas_size, gutter)
        if cells is not None:
            break
        tpm *= 0.9
    else:
        raise ValueError(f"{len(extents_m)} surfaces do not fit a {atlas_size}^2 atlas; raise atlas_size")
    image = np.zeros((atlas_size, atlas_size, 3), np.uint8)
    for cell, material in zip(cells, materials, strict=True):
        plain = plain_walls > 0 and material in ("wall", "ceiling") and rng.random() < plain_walls
        tex = procedural_texture(rng, cell.height, cell.width, material, tpm, plain=plain)
        image[cell.y : cell.y + cell.height, cell.x : cell.x + cell.width] = tex
        # replicate the border into the gutter so lower mip levels do not bleed neighbours in
        g = gutter // 2
        y0, y1, x0, x1 = cell.y, cell.y + cell.height, cell.x, cell.x + cell.width
        image[max(0, y0 - g) : y0, x0:x1] = tex[:1]
        image[y1 : y1 + g, x0:x1] = tex[-1:]
        image[max(0, y0 - g) : y1 + g, max(0, x0 - g) : x0] = image[max(0, y0 - g) : y1 + g, x0 : x0 + 1]
        image[max(0, y0 - g) : y1 + g, x1 : x1 + g] = image[max(0, y0 - g) : y1 + g, x1 - 1 : x1]
    return Atlas(image=image, cells=cells, texels_per_metre=tpm)
