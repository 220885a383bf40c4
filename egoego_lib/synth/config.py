"""The ARES generator's configuration: everything that decides what a dataset contains.

Two runs with equal configs and equal motions write the same sequences (same motion.npz,
scene.json, camera.json, depth and decoded frames). ``dataset.json`` records the config; a resumed
or sharded run must use the same one.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

import numpy as np

from egoego_lib.render.camera import HeadCamera
from egoego_lib.render.effects import CameraEffects
from egoego_lib.scene.placement import PlacementConfig
from egoego_lib.scene.procedural import ProceduralSceneConfig
from egoego_lib.scene.texture import Textures
from egoego_lib.slam.intrinsics import Intrinsics
from egoego_lib.slam.lens import Lens, render_fov_for

UpAxis = Literal["z", "y"]


@dataclass(frozen=True)
class SynthConfig:
    """An ARES-style synthetic dataset."""

    seed: int = 0
    """Seeds the scenes, the split, the window-to-scene assignment and every placement."""
    scenes: int = 4
    """Procedural scenes to generate (file scenes come on top)."""
    scene_files: tuple[str, ...] = ()
    """Scene meshes (.ply/.obj/.glb...) to use besides the procedural ones."""
    floor_height: float | None = None
    """File scenes: floor height in the files (None: detect, unless floor_label is given)."""
    floor_label: str | None = None
    """File scenes: semantic label of the floor (geometry name or Replica class)."""
    up_axis: UpAxis = "z"
    """File scenes: their up axis."""
    test_fraction: float = 0.25
    """Share of scenes held out as unseen test scenes (the paper: 5 of 18)."""
    copies: int = 1
    """Scenes each motion window is placed in (distinct scenes, at most the number of scenes)."""
    size: int = 224
    """Square image side, pixels (ARES: 224)."""
    fov_deg: float = 90.0
    """Field of view, degrees (habitat-sim's default, which ARES uses)."""
    crf: int = 23
    """libx264 constant rate factor of video.mp4 (lower = better; 23, x264's default, is a compressed
    recording as a head-mounted camera writes it; 18 is visually lossless)."""
    lens: str = "pinhole"
    """The recording camera's lens (:mod:`egoego_lib.slam.lens`: ``pinhole``, ``opencv:k1,k2,p1,p2[,k3]`` or
    ``fisheye:k1,k2,k3,k4``, with the intrinsics of ``size`` and ``fov_deg``). A distorted lens renders a
    wider pinhole image (:attr:`render_camera`) and remaps it through the lens (frames and depth);
    camera.json records the lens, so SLAM and the flow features undistort the video on input, as a user's
    GoPro video with ``--lens``. Pinhole by default: ARES-tiny and the stage-1 models trained on it stay
    comparable (undistortion with the true coefficients gives SLAM a pinhole camera again; what remains is
    the remap's resampling). ``opencv:-0.3,0.08,0,0`` is a GoPro-like barrel."""
    effects: CameraEffects = field(default_factory=CameraEffects)
    """Motion blur, auto-exposure and sensor noise (:mod:`egoego_lib.render.effects`; a head-mounted camera
    by default, ``CameraEffects.clean()`` for the renderer's frames as they are)."""
    depth: bool = True
    """Write depth.npz (uint16 millimetres)."""
    flow: bool = False
    """Write flow.npz: ground-truth forward optical flow (float16; large)."""
    skip_short: bool = False
    """Record motions shorter than one minimal window as rejects instead of failing."""
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    procedural: ProceduralSceneConfig = field(default_factory=ProceduralSceneConfig)

    def __post_init__(self) -> None:
        if self.scenes < 0:
            raise ValueError(f"scenes must be >= 0, got {self.scenes}")
        if not 0.0 <= self.test_fraction < 1.0:
            raise ValueError(f"test_fraction must be in [0, 1), got {self.test_fraction}")
        if self.copies < 1:
            raise ValueError(f"copies must be >= 1, got {self.copies}")
        if self.size % 2:
            raise ValueError(f"size must be even (yuv420p video), got {self.size}")
        if self.floor_height is not None and self.floor_label is not None:
            raise ValueError("give floor_height or floor_label, not both")
        lens = self.lens_model  # a malformed --lens fails here, before anything is rendered
        if self.flow and not lens.is_pinhole:
            raise ValueError(
                f"flow ground truth (--flow) is computed for a pinhole camera; the {lens.spec()} lens has none: "
                "synthesize with --lens pinhole or without --flow"
            )
        render_fov_for(self.intrinsics, lens)

    @property
    def camera(self) -> HeadCamera:
        """The recording camera's pinhole part (the intrinsics its lens coefficients belong to)."""
        return HeadCamera(width=self.size, height=self.size, fov_y_deg=self.fov_deg)

    @property
    def intrinsics(self) -> Intrinsics:
        """:attr:`camera` as SLAM's :class:`Intrinsics` (what camera.json records)."""
        return Intrinsics.from_camera_json(self.camera.to_json())

    @property
    def lens_model(self) -> Lens:
        return Lens.parse(self.lens)

    @property
    def render_camera(self) -> HeadCamera:
        """The pinhole camera the renderer draws: :attr:`camera` for a pinhole lens; for a distorted one, wide
        enough for every ray the lens records, at the same focal length (the image centre keeps its detail)."""
        lens = self.lens_model
        if lens.is_pinhole:
            return self.camera
        fov = render_fov_for(self.intrinsics, lens)
        f = self.camera.fy
        side = 2 * int(np.ceil(f * np.tan(np.radians(fov) / 2.0)))  # then the fov of exactly that focal
        return HeadCamera(
            width=side, height=side, fov_y_deg=float(np.degrees(2.0 * np.arctan(side / (2.0 * f))))
        )

    def variant(self, lens: str | None = None, textures: Textures | None = None) -> SynthConfig:
        """The same dataset through another lens and / or with other procedural textures."""
        out = self if lens is None else replace(self, lens=lens)
        if textures is not None:
            out = replace(out, procedural=replace(out.procedural, textures=textures))
        return out

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["scene_files"] = list(self.scene_files)
        if self.lens_model.is_pinhole:  # datasets from before the lens field keep their digest
            del data["lens"]
        if self.procedural.textures == "noise":  # and from before photo textures
            del data["procedural"]["textures"]
        return json.loads(json.dumps(data))  # tuples -> lists, as they come back from disk

    @property
    def digest(self) -> str:
        """Short hash of the config (what dataset.json is checked against on resume)."""
        return hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode()).hexdigest()[:12]


def camera_description(config_json: dict[str, Any]) -> str:
    """How a dataset's frames were made, in words, from ``dataset.json``'s ``config`` (older datasets have no
    ``effects`` entry: their frames are clean renders)."""
    fx = config_json.get("effects")
    crf = config_json.get("crf", 18)
    lens = Lens.parse(config_json.get("lens", "pinhole"))
    optics = "" if lens.is_pinhole else f"a {lens.spec()} lens, "
    if not fx:
        return f"clean renders ({optics}no camera effects recorded; x264 crf {crf})"
    effects = CameraEffects(**fx)
    if not effects.any:
        return f"clean renders ({optics}x264 crf {crf})"
    parts = [optics.removesuffix(", ")] if optics else []
    if effects.blur:
        parts.append(f"{effects.exposure_ms:g} ms motion blur")
    if effects.auto_exposure:
        parts.append(f"auto-exposure ({effects.ae_time_s:g} s loop)")
    if effects.noise:
        parts.append(f"sensor noise (read {effects.read_noise:g})")
    return f"head-mounted camera renders ({', '.join(parts)}; x264 crf {crf})"
