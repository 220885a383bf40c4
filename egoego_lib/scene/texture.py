"""Non-repeating procedural textures and the texture atlas they are packed into.

Every surface of a procedural scene gets its own atlas cell filled with its own random texture:
multi-octave value noise mapped through a random palette, plus random rectangles, discs and lines
("posters", stains, planks). Nothing repeats, so feature matching, optical flow and SLAM never see
two identical patches (tiled textures make SLAM jump between copies). Cells are sized by the
surface's metric size times a texel density (texels per metre), and packed into one square atlas
by a shelf packer with a gutter against bleeding at lower mip levels.

``textures="photos"`` (:func:`photo_texture`) draws surfaces from real photographs instead: the CC0 /
public-domain images that ship inside the scikit-image wheel (:data:`PHOTOS`, listed with their sources and
licences in every dataset.json that uses them). Brick, gravel and grass become walls, floors and fabric as
mosaics of randomly cropped, flipped and turned tiles tinted by the surface's palette (no two tiles alike,
so nothing repeats exactly); the colour photographs hang as framed pictures, on plain walls too.

All randomness comes from a ``numpy.random.Generator``; cv2 is used only for deterministic resizes
and drawing.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

Material = Literal["floor", "wall", "ceiling", "wood", "fabric", "painted"]
MATERIALS: tuple[Material, ...] = ("floor", "wall", "ceiling", "wood", "fabric", "painted")
Textures = Literal["noise", "photos"]
TEXTURES: tuple[Textures, ...] = ("noise", "photos")


def check_textures(textures: str) -> None:
    if textures not in TEXTURES:
        raise ValueError(f"textures must be 'noise' or 'photos', got {textures!r}")


@dataclass(frozen=True)
class Photo:
    """An image that ships inside the scikit-image wheel (``skimage.data.<name>()``)."""

    name: str
    metres: float
    """What the image's width spans on a surface (surfaces) or at most (pictures)."""
    source: str
    licence: str
    turns: bool = True
    """Tiles may turn by 90 degrees (not bricks: their courses stay horizontal)."""
    upright: int = 0
    """Quarter turns that put the image upright (skimage's brick comes turned by 90 degrees)."""


PHOTOS: dict[str, Photo] = {
    "brick": Photo(
        "brick",
        1.6,
        "skimage.data.brick (CC0Textures Bricks25, via scikit-image 0.26.0)",
        "CC0-1.0",
        turns=False,
        upright=1,
    ),
    "gravel": Photo(
        "gravel", 0.8, "skimage.data.gravel (CC0Textures Gravel04, via scikit-image 0.26.0)", "CC0-1.0"
    ),
    "grass": Photo(
        "grass",
        0.6,
        "skimage.data.grass (DeviantArt linolafett Grass-01, via scikit-image 0.26.0)",
        "CC0-1.0",
    ),
    "coffee": Photo(
        "coffee",
        0.7,
        "skimage.data.coffee (Rachel Michetti, Pikolo Espresso Bar, via scikit-image)",
        "CC0-1.0",
    ),
    "chelsea": Photo(
        "chelsea", 0.6, "skimage.data.chelsea (Stefan van der Walt, via scikit-image)", "CC0-1.0"
    ),
    "astronaut": Photo(
        "astronaut", 0.6, "skimage.data.astronaut (NASA Great Images, via scikit-image)", "public domain"
    ),
    "rocket": Photo("rocket", 0.8, "skimage.data.rocket (SpaceX Photos, via scikit-image)", "public domain"),
}
"""The photographs ``textures="photos"`` uses, with their sources and licences (scikit-image's data docs)."""
_SURFACE_PHOTOS: dict[Material, tuple[str, ...]] = {
    "floor": ("gravel", "grass"),
    "wall": ("brick",),
    "fabric": ("grass",),
}
_PICTURES = ("coffee", "chelsea", "astronaut", "rocket")


def load_photo(name: str) -> np.ndarray:
    """(H, W) uint8 (surfaces) or (H, W, 3) uint8 (pictures) from the scikit-image wheel (no download)."""
    if name not in PHOTOS:
        raise ValueError(f"no photo {name!r}; one of {', '.join(PHOTOS)}")
    return _photo_cache(name)


@functools.cache
def _photo_cache(name: str) -> np.ndarray:
    try:
        from skimage import data
    except ImportError as e:  # pragma: no cover - environment.txt installs it
        raise ImportError("textures='photos' needs scikit-image (pip install -r environment.txt)") from e
    img = np.ascontiguousarray(getattr(data, name)())
    img.setflags(write=False)
    return img


def photo_credits() -> list[dict[str, str]]:
    """What dataset.json records for a dataset with photo textures."""
    return [{"image": p.name, "source": p.source, "licence": p.licence} for p in PHOTOS.values()]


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


def _mosaic(
    rng: np.random.Generator,
    photo: np.ndarray,
    height: int,
    width: int,
    tile: int,
    turns: bool = True,
    upright: int = 0,
) -> np.ndarray:
    """(H, W) float32 in [0, 1]: ``tile``-texel squares, each a random crop of ``photo`` resized to ``tile``,
    turned ``upright`` quarter turns, then randomly flipped and turned (by a multiple of 90 degrees with
    ``turns``, else by 0 or 180); grey levels stretched from the photo's 2-98 % range to [0, 1]."""
    lo, hi = np.percentile(photo, [2, 98])
    out = np.empty((height, width), np.float32)
    ph, pw = photo.shape[:2]
    crop = min(ph, pw) // 2
    for y in range(0, height, tile):
        for x in range(0, width, tile):
            y0, x0 = int(rng.integers(0, ph - crop + 1)), int(rng.integers(0, pw - crop + 1))
            t = cv2.resize(photo[y0 : y0 + crop, x0 : x0 + crop], (tile, tile), interpolation=cv2.INTER_AREA)
            t = np.rot90(t, upright + (int(rng.integers(0, 4)) if turns else 2 * int(rng.integers(0, 2))))
            if rng.random() < 0.5:
                t = t[:, ::-1]
            h, w = min(tile, height - y), min(tile, width - x)
            out[y : y + h, x : x + w] = t[:h, :w]
    return np.clip((out - lo) / max(hi - lo, 1.0), 0.0, 1.0)


def _hang_pictures(rng: np.random.Generator, img: np.ndarray, tpm: float, per_m2: float) -> None:
    """Framed colour photographs (:data:`_PICTURES`), sized in metres, drawn in place."""
    h, w = img.shape[:2]
    n = int(rng.poisson(per_m2 * (h / tpm) * (w / tpm)))
    for _ in range(n):
        name = _PICTURES[int(rng.integers(0, len(_PICTURES)))]
        photo = load_photo(name)
        side = rng.uniform(0.4, 1.0) * PHOTOS[name].metres * tpm
        ph, pw = photo.shape[:2]
        ww, hh = int(max(4, side)), int(max(4, side * ph / pw))
        if ww + 4 >= w or hh + 4 >= h:
            continue
        x0, y0 = int(rng.integers(2, w - ww - 1)), int(rng.integers(2, h - hh - 1))
        frame = max(1, int(0.02 * tpm))
        colour = tuple(int(c) for c in rng.integers(0, 90, 3))
        cv2.rectangle(img, (x0 - frame, y0 - frame), (x0 + ww + frame, y0 + hh + frame), colour, -1)
        img[y0 : y0 + hh, x0 : x0 + ww] = cv2.resize(photo, (ww, hh), interpolation=cv2.INTER_AREA)


def photo_texture(
    rng: np.random.Generator,
    height: int,
    width: int,
    material: Material,
    texels_per_metre: float,
    plain: bool = False,
) -> np.ndarray:
    """One surface's texture from photographs (module docstring), (H, W, 3) uint8. Walls, floors and fabric
    are tinted photo mosaics; wood, painted surfaces and ceilings keep :func:`procedural_texture`'s noise
    (no photo of them ships); walls, plain or not, get framed pictures."""
    names = _SURFACE_PHOTOS.get(material, ())
    if plain or not names:
        img = procedural_texture(rng, height, width, material, texels_per_metre, plain=plain)
        if material == "wall":
            _hang_pictures(rng, img, texels_per_metre, per_m2=0.08 if plain else 0.04)
        return img
    pal = _palette(rng, material)
    name = names[int(rng.integers(0, len(names)))]
    photo = PHOTOS[name]
    tile = max(4, round(photo.metres * texels_per_metre / 2))  # a crop of half the photo
    gray = _mosaic(rng, load_photo(name), height, width, tile, photo.turns, photo.upright)
    shade = value_noise(rng, height, width, max(4.0, 1.5 * texels_per_metre), 3)
    img = pal[0] * (0.45 + 0.75 * gray[..., None])  # the photo's light and shade in the surface's colour
    img *= 0.85 + 0.3 * shade[..., None]  # uneven light and dirt over metres
    img = np.clip(img * 255.0, 0, 255).astype(np.uint8)
    if material == "wall":
        _hang_pictures(rng, img, texels_per_metre, per_m2=0.04)
    return img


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
    textures: Textures = "noise",
) -> Atlas:
    """One unique texture per surface of metric size ``extents_m[i] = (width, height)``; a share
    ``plain_walls`` of the walls and ceilings is painted plain (``procedural_texture(plain=True)``);
    ``textures`` "photos": :func:`photo_texture` instead of :func:`procedural_texture`.

    The density starts at ``texels_per_metre`` and is lowered by 10 % steps until all cells fit.
    """
    check_textures(textures)
    draw = photo_texture if textures == "photos" else procedural_texture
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
        tex = draw(rng, cell.height, cell.width, material, tpm, plain=plain)
        image[cell.y : cell.y + cell.height, cell.x : cell.x + cell.width] = tex
        # replicate the border into the gutter so lower mip levels do not bleed neighbours in
        g = gutter // 2
        y0, y1, x0, x1 = cell.y, cell.y + cell.height, cell.x, cell.x + cell.width
        image[max(0, y0 - g) : y0, x0:x1] = tex[:1]
        image[y1 : y1 + g, x0:x1] = tex[-1:]
        image[max(0, y0 - g) : y1 + g, max(0, x0 - g) : x0] = image[max(0, y0 - g) : y1 + g, x0 : x0 + 1]
        image[max(0, y0 - g) : y1 + g, x1 : x1 + g] = image[max(0, y0 - g) : y1 + g, x1 - 1 : x1]
    return Atlas(image=image, cells=cells, texels_per_metre=tpm)
