"""The ARES generator's configuration: everything that decides what a dataset contains.

Two runs with equal configs and equal motions write the same sequences (same motion.npz,
scene.json, camera.json, depth and decoded frames). ``dataset.json`` records the config; a resumed
or sharded run must use the same one.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from egoego_lib.render.camera import HeadCamera
from egoego_lib.render.effects import CameraEffects
from egoego_lib.scene.placement import PlacementConfig
from egoego_lib.scene.procedural import ProceduralSceneConfig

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

    @property
    def camera(self) -> HeadCamera:
        return HeadCamera(width=self.size, height=self.size, fov_y_deg=self.fov_deg)

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["scene_files"] = list(self.scene_files)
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
    if not fx:
        return f"clean renders (no camera effects recorded; x264 crf {crf})"
    effects = CameraEffects(**fx)
    if not effects.any:
        return f"clean renders (x264 crf {crf})"
    parts = []
    if effects.blur:
        parts.append(f"{effects.exposure_ms:g} ms motion blur")
    if effects.auto_exposure:
        parts.append(f"auto-exposure ({effects.ae_time_s:g} s loop)")
    if effects.noise:
        parts.append(f"sensor noise (read {effects.read_noise:g})")
    return f"head-mounted camera renders ({', '.join(parts)}; x264 crf {crf})"
