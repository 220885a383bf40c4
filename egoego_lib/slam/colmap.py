"""Monocular SLAM substitute on the CPU: pycolmap (COLMAP 4) structure from motion on a video.

Recipe (reference/TOOLCHAIN.md section 4): one shared PINHOLE camera with the **known intrinsics,
frozen** (self-calibration at 224 px breaks the result); SIFT features; **sequential matching**
(each frame against the next ``overlap``, ``quadratic_overlap`` off); **global mapping** (GLOMAP,
built into pycolmap 4) by default, **incremental mapping** as a fallback when the global mapper's
largest model registers fewer than ``fallback_below`` of the frames (the larger result wins).
Every reconstruction of the returned dict becomes a gauge; :mod:`egoego_lib.slam.postprocess`
merges them, fills short gaps and checks the result.

Speed at 224 x 224 (2 cores, bench/bench_slam.py): SIFT from the original resolution
(``first_octave = 0``) instead of COLMAP's default 2x upsampling (-1) is about 3x faster in
extraction, matching and mapping with similar accuracy at ~0.1-0.5 % ATE on textured rooms.

pycolmap 4.x details handled here: ``image.cam_from_world()`` is a method (3.x: a property) giving
world -> camera; camera -> world is its inverse; frames are recovered from the image names
(``000123.png``); glog output is silenced (``logging.minloglevel = 2``, ~1600 lines otherwise).
Results are bit-reproducible with ``num_threads=1``; with 2 threads RANSAC and the solvers vary
slightly from run to run.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from jaxtyping import UInt8

from egoego_lib.conventions import FPS
from egoego_lib.slam.base import SlamResult
from egoego_lib.slam.inputs import check_frames
from egoego_lib.slam.intrinsics import Intrinsics
from egoego_lib.slam.postprocess import QualityConfig, build_result

Array = np.ndarray
Mapper = Literal["global", "incremental"]


@dataclass(frozen=True)
class ColmapConfig:
    """pycolmap SfM as a SLAM backend."""

    mapper: Mapper = "global"
    """global (GLOMAP: rotation averaging + global positioning; faster, more accurate here) or incremental."""
    fallback: bool = True
    """Also run the incremental mapper when the global one registers too few frames; keep the better."""
    fallback_below: float = 0.8
    """Fraction of frames the global mapper's largest model must register to skip the fallback."""
    max_features: int = 2048
    """SIFT features per image."""
    first_octave: int = 0
    """SIFT first octave: 0 = the image's own resolution (fast); -1 = upsample 2x (COLMAP's default, ~3x slower)."""
    overlap: int = 10
    """Sequential matching: each frame is matched with the next ``overlap`` frames."""
    max_image_side: int = 640
    """Frames larger than this are downscaled (area filter) before SLAM; intrinsics follow."""
    num_threads: int = 2
    """Threads for extraction, matching and mapping (1 = bit-reproducible)."""
    seed: int = 0
    """RANSAC and mapper random seed."""
    max_mapping_seconds: float = 300.0
    """Give up the incremental mapper after this long."""
    verbose: bool = False
    """Let COLMAP's glog messages through."""
    quality: QualityConfig = field(default_factory=QualityConfig)

    def __post_init__(self) -> None:
        if self.overlap < 1:
            raise ValueError(f"overlap must be >= 1, got {self.overlap}")
        if self.max_features < 64:
            raise ValueError(f"max_features must be >= 64, got {self.max_features}")
        if self.first_octave not in (-1, 0, 1):
            raise ValueError(f"first_octave must be -1, 0 or 1, got {self.first_octave}")


def _silence(verbose: bool) -> None:
    import pycolmap

    level = 0 if verbose else 2
    pycolmap.logging.minloglevel = level
    pycolmap.logging.stderrthreshold = level


def _write_frames(frames: Array, folder: Path) -> list[str]:
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    names = []
    for i, f in enumerate(frames):
        name = f"{i:06d}.png"
        if not cv2.imwrite(
            str(folder / name), cv2.cvtColor(f, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1]
        ):
            raise OSError(f"{folder / name}: could not write the frame")
        names.append(name)
    return names


def points_per_frame(rec: Any, num_frames: int) -> Array:
    """(T,) number of 3D points each registered image of a reconstruction observes (0 otherwise)."""
    count = np.zeros(num_frames, dtype=np.int64)
    for image in rec.images.values():
        if image.has_pose:
            count[int(Path(image.name).stem)] = image.num_points3D
    return count


def reconstruction_poses(rec: Any, num_frames: int) -> Array:
    """(T, 4, 4) ``T_slam_cam`` of one pycolmap reconstruction; NaN for frames it lacks."""
    T = np.full((num_frames, 4, 4), np.nan)
    for image in rec.images.values():
        if not image.has_pose:
            continue
        i = int(Path(image.name).stem)
        M = np.asarray(image.cam_from_world().matrix(), dtype=np.float64)  # 3x4, world -> camera
        R, t = M[:, :3], M[:, 3]
        T[i] = np.eye(4)
        T[i, :3, :3] = R.T
        T[i, :3, 3] = -R.T @ t
    return T


def _points(recs: list[Any], max_points: int = 20000) -> tuple[Array, Array, Array]:
    xyz, gauge, rgb = [], [], []
    for g, rec in enumerate(recs):
        for p in rec.points3D.values():
            if p.track.length() >= 3:
                xyz.append(p.xyz)
                rgb.append(p.color)
                gauge.append(g)
    if not xyz:
        return np.zeros((0, 3), np.float32), np.zeros(0, np.int32), np.zeros((0, 3), np.uint8)
    xyz_a = np.asarray(xyz, np.float32)
    keep = np.linspace(0, len(xyz_a) - 1, min(len(xyz_a), max_points)).astype(int)
    return xyz_a[keep], np.asarray(gauge, np.int32)[keep], np.asarray(rgb, np.uint8)[keep]


class ColmapBackend:
    """pycolmap structure from motion behind the :class:`~egoego_lib.slam.base.SlamBackend` protocol."""

    name = "colmap"

    def __init__(self, config: ColmapConfig | None = None, work_dir: str | Path | None = None) -> None:
        """``work_dir``: keep the images, database and models there (default: a temporary folder)."""
        self.config = config or ColmapConfig()
        self.work_dir = None if work_dir is None else Path(work_dir)

    def run(self, frames: UInt8[Array, "T H W 3"], K: Intrinsics, fps: float = FPS) -> SlamResult:
        check_frames(frames, source="colmap input")
        if self.work_dir is not None:
            self.work_dir.mkdir(parents=True, exist_ok=True)
            return self._run(np.asarray(frames), K, fps, self.work_dir)
        with tempfile.TemporaryDirectory(prefix="egoego_colmap_") as tmp:
            return self._run(np.asarray(frames), K, fps, Path(tmp))

    def _run(self, frames: Array, K: Intrinsics, fps: float, work: Path) -> SlamResult:
        import cv2
        import pycolmap

        cfg = self.config
        _silence(cfg.verbose)
        pycolmap.set_random_seed(cfg.seed)
        t_start = time.perf_counter()
        timings: dict[str, float] = {}
        h, w = frames.shape[1:3]
        if (K.width, K.height) != (w, h):
            raise ValueError(f"intrinsics are for {K.width}x{K.height} images, frames are {w}x{h}")
        scale = min(1.0, cfg.max_image_side / max(h, w))
        if scale < 1.0:
            size = (round(w * scale), round(h * scale))
            frames = np.stack([cv2.resize(f, size, interpolation=cv2.INTER_AREA) for f in frames])
            K = K.resized(*size)
        images, db = work / "images", work / "database.db"
        if db.exists():
            db.unlink()
        t0 = time.perf_counter()
        _write_frames(frames, images)
        timings["write"] = time.perf_counter() - t0

        reader = pycolmap.ImageReaderOptions()
        reader.camera_model = "PINHOLE"
        reader.camera_params = K.params()
        extraction = pycolmap.FeatureExtractionOptions()
        extraction.num_threads = cfg.num_threads
        extraction.sift.max_num_features = cfg.max_features
        extraction.sift.first_octave = cfg.first_octave
        t0 = time.perf_counter()
        pycolmap.extract_features(
            db,
            images,
            camera_mode=pycolmap.CameraMode.SINGLE,
            reader_options=reader,
            extraction_options=extraction,
            device=pycolmap.Device.cpu,
        )
        timings["extract"] = time.perf_counter() - t0

        matching = pycolmap.FeatureMatchingOptions()
        matching.num_threads = cfg.num_threads
        pairing = pycolmap.SequentialPairingOptions()
        pairing.overlap = cfg.overlap
        pairing.quadratic_overlap = False
        pairing.num_threads = cfg.num_threads
        verification = pycolmap.TwoViewGeometryOptions()
        verification.ransac.random_seed = cfg.seed
        t0 = time.perf_counter()
        pycolmap.match_sequential(
            db,
            matching_options=matching,
            pairing_options=pairing,
            verification_options=verification,
            device=pycolmap.Device.cpu,
        )
        timings["match"] = time.perf_counter() - t0

        n = len(frames)
        t0 = time.perf_counter()
        recs = self._map(cfg.mapper, db, images, work / f"sparse_{cfg.mapper}")
        timings[f"map_{cfg.mapper}"] = time.perf_counter() - t0
        mapper_used: str = cfg.mapper
        fallback: dict[str, Any] | None = None
        best = max((r.num_reg_images() for r in recs), default=0)
        if cfg.mapper == "global" and cfg.fallback and best < cfg.fallback_below * n:
            t0 = time.perf_counter()
            alt = self._map("incremental", db, images, work / "sparse_incremental")
            timings["map_incremental"] = time.perf_counter() - t0
            alt_best = max((r.num_reg_images() for r in alt), default=0)
            fallback = {"global_registered": best, "incremental_registered": alt_best}
            if alt_best > best:
                recs, mapper_used = alt, "incremental"
            fallback["kept"] = mapper_used

        poses = [reconstruction_poses(r, n) for r in recs]
        counts = [points_per_frame(r, n) for r in recs]
        main = max(recs, key=lambda r: r.num_reg_images()) if recs else None
        reproj = float(main.compute_mean_reprojection_error()) if main is not None else None
        params = [np.asarray(r.cameras[next(iter(r.cameras))].params).tolist() for r in recs]
        diagnostics: dict[str, Any] = {
            "mapper": mapper_used,
            "fallback": fallback,
            "models": [int(r.num_reg_images()) for r in recs],
            "reprojection_error_px": reproj,
            "intrinsics_used": K.params(),
            "camera_params_after": params,
            "image_scale": scale,
            "config": asdict(cfg),
        }
        timings["total"] = time.perf_counter() - t_start
        if not poses:
            poses, counts = [np.full((n, 4, 4), np.nan)], [np.zeros(n, np.int64)]
        result, order = build_result(
            poses, self.name, fps, cfg.quality, reproj, counts, timings=timings, diagnostics=diagnostics
        )
        pts, pts_gauge, rgb = _points([recs[m] for m in order] if recs else [])
        return replace(result, points=pts, points_gauge=pts_gauge, points_rgb=rgb)

    def _map(self, mapper: Mapper, db: Path, images: Path, out: Path) -> list[Any]:
        import pycolmap

        cfg = self.config
        out.mkdir(parents=True, exist_ok=True)
        if mapper == "global":
            opts = pycolmap.GlobalPipelineOptions()
            opts.num_threads = cfg.num_threads
            opts.random_seed = cfg.seed
            opts.mapper.num_threads = cfg.num_threads
            opts.mapper.random_seed = cfg.seed
            ba = opts.mapper.bundle_adjustment
            ba.refine_focal_length = False  # known intrinsics stay frozen
            ba.refine_principal_point = False
            ba.refine_extra_params = False
            recs = pycolmap.global_mapping(db, images, out, opts)
        else:
            opts = pycolmap.IncrementalPipelineOptions()
            opts.num_threads = cfg.num_threads
            opts.random_seed = cfg.seed
            opts.ba_refine_focal_length = False
            opts.ba_refine_principal_point = False
            opts.ba_refine_extra_params = False
            opts.mapper.abs_pose_refine_focal_length = False
            opts.mapper.abs_pose_refine_extra_params = False
            opts.max_runtime_seconds = int(cfg.max_mapping_seconds)
            recs = pycolmap.incremental_mapping(db, images, out, opts)
        return list(recs.values())
