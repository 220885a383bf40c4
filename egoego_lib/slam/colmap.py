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

Long videos (:mod:`egoego_lib.slam.chunks`): beyond ``chunk_frames`` mapped frames the video is mapped in
overlapping chunks, each with its own database and images (deleted as it goes), and the chunks are merged
by similarity transforms, so time and memory grow linearly; ``stride`` maps every k-th frame only and
interpolates the others. Videos of at most ``chunk_frames`` frames at stride 1 run exactly as before.
"""

from __future__ import annotations

import itertools
import shutil
import tempfile
import time
import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from jaxtyping import UInt8

from egoego_lib.conventions import FPS
from egoego_lib.geometry.transforms import Sim3
from egoego_lib.slam.base import SlamQualityWarning, SlamResult
from egoego_lib.slam.chunks import ChunkMerger, chunk_ranges, expand_strided
from egoego_lib.slam.inputs import check_frames
from egoego_lib.slam.intrinsics import Intrinsics
from egoego_lib.slam.postprocess import QualityConfig, build_result, find_jumps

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
    stride: int = 1
    """Map every ``stride``-th frame only; the frames in between are interpolated (and count as registered)."""
    chunk_frames: int = 150
    """Map longer videos (counted in mapped frames) in chunks of this many frames; 0 = never chunk. On the
    long-walk video 450 frames in one piece took 5x the time of 150, and 300-frame chunks drifted more than
    150-frame ones."""
    chunk_overlap: int = 30
    """Frames shared by consecutive chunks (their poses fit the similarity that joins them)."""
    chunk_mapper: Mapper | None = "incremental"
    """Mapper for the chunks of a long video (None: ``mapper``). On the 60 s long-walk video (stride 2,
    150-frame chunks) the global mapper drifted 2-13 degrees in rotation within a minute and the incremental
    one stayed within 3 degrees (ATE 0.97 % of the path against 2.0 %), in the same time."""
    global_ba_ratio: float = 1.1
    """Incremental mapper: a global bundle adjustment whenever the model grew by this factor (COLMAP's 1.1)."""
    refine_focal: bool = False
    """Refine the focal length (and the distortion of a radial ``camera_model``) in bundle adjustment:
    self-calibration, the given intrinsics are only the starting guess and the result's
    ``camera_params_after`` holds the estimate. Off: known intrinsics stay frozen."""
    camera_model: Literal["PINHOLE", "RADIAL"] = "PINHOLE"
    """COLMAP camera model: PINHOLE (fx, fy, cx, cy) or RADIAL (f, cx, cy, k1, k2: OpenCV's k1, k2 without
    tangential terms; starts at k = 0), for self-calibration of a distorted video."""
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
        if self.stride < 1:
            raise ValueError(f"stride must be >= 1, got {self.stride}")
        if self.chunk_frames and not 2 * self.overlap <= self.chunk_overlap < self.chunk_frames // 2:
            raise ValueError(
                f"chunk_overlap must be in [2 * overlap, chunk_frames / 2) = [{2 * self.overlap}, "
                f"{self.chunk_frames // 2}), got {self.chunk_overlap}"
            )


def _silence(verbose: bool) -> None:
    import pycolmap

    level = 0 if verbose else 2
    pycolmap.logging.minloglevel = level
    pycolmap.logging.stderrthreshold = level


def _write_frames(frames: Array, folder: Path, threads: int = 2) -> list[str]:
    """The frames as PNG files ``000000.png``, ... (fast compression) for COLMAP's feature extractor, written
    by ``threads`` threads (OpenCV's encoder releases the GIL: a 2-minute video's 1800 frames 7.7 -> 4 s)."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    names = [f"{i:06d}.png" for i in range(len(frames))]

    def write(i: int) -> None:
        bgr = cv2.cvtColor(np.ascontiguousarray(frames[i]), cv2.COLOR_RGB2BGR)
        if not cv2.imwrite(str(folder / names[i]), bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
            raise OSError(f"{folder / names[i]}: could not write the frame")

    if threads <= 1 or len(frames) < 8:
        for i in range(len(frames)):
            write(i)
    else:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(write, range(len(frames))))  # list(): re-raises a worker's error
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


@dataclass
class _Chunk:
    """One chunk's reconstructions (largest first), in the chunk's frame indices."""

    poses: list[Array]
    counts: list[Array]
    points: list[tuple[Array, Array, Array]]
    reprojection: float | None
    main_frames: int
    mapper: str
    fallback: dict[str, Any] | None
    models: list[int]
    camera_params: list[list[float]]


def _chunk_jumps(poses: list[Array], quality: QualityConfig) -> list[str]:
    """Position and rotation jumps (:func:`~egoego_lib.slam.postprocess.find_jumps`) in the largest model
    (``poses``: every model's, largest first)."""
    if not poses:
        return []
    T = poses[0]
    segment = np.where(np.isfinite(T).all(axis=(1, 2)), 0, -1)
    return find_jumps(np.where(np.isnan(T), 0.0, T), segment, quality)


def _main_track(chunk: _Chunk, a: int, m: int) -> Array:
    """A chunk's largest model lifted to all ``m`` mapped frames (NaN outside the chunk, or everywhere)."""
    return _lift(chunk.poses[0], a, m, np.nan) if chunk.poses else np.full((m, 4, 4), np.nan)


def _lift(local: Array, a: int, m: int, fill: float) -> Array:
    out = np.full((m, *local.shape[1:]), fill, dtype=local.dtype if fill == 0 else np.float64)
    out[a : a + len(local)] = local
    return out


def _assemble_chunks(
    chunks: list[_Chunk], ranges: list[tuple[int, int]], m: int, merger: ChunkMerger
) -> tuple[list[Array], list[Array], list[tuple[int, Array, Array]], list[dict[str, Any]]]:
    """Models (m, 4, 4), points seen per frame, points (model, xyz, rgb) and per-chunk alignment facts.

    One chunk: its reconstructions as they are. Several: each chunk's largest model, merged into the track
    as the chunks came (``merger``); the smaller ones stay separate gauges."""
    if len(chunks) == 1:
        c = chunks[0]
        return c.poses, c.counts, [(i, p[0], p[2]) for i, p in enumerate(c.points)], []
    merged, into, alignments = merger.models, merger.into, merger.alignments
    counts = [np.zeros(m, np.int64) for _ in merged]
    for c, (a, _b), k in zip(chunks, ranges, into, strict=True):
        if c.counts:
            lifted = _lift(c.counts[0], a, m, 0)
            own = np.isfinite(merged[k]).all(axis=(1, 2)) & (counts[k] == 0)
            counts[k][own] = lifted[own]
    models, points = list(merged), []
    for c, k, al in zip(chunks, into, alignments, strict=True):
        if c.points:
            xyz = (al.sim3 or Sim3.identity()).apply(c.points[0][0].astype(np.float64)).astype(np.float32)
            points.append((k, xyz, c.points[0][2]))
    for c, (a, _b) in zip(chunks, ranges, strict=True):  # a chunk's smaller models: gauges of their own
        for P, cnt, pts in zip(c.poses[1:], c.counts[1:], c.points[1:], strict=True):
            points.append((len(models), pts[0], pts[2]))
            models.append(_lift(P, a, m, np.nan))
            counts.append(_lift(cnt, a, m, 0))
    info = [
        {
            "frames": [int(a), int(b)],
            "models": c.models,
            "mapper": c.mapper,
            "joined": al.sim3 is not None,
            "loose": al.loose,
            "shared_frames": al.common,
            "residual": None if not np.isfinite(al.residual) else round(al.residual, 5),
            "rotation_deg": None if not np.isfinite(al.rotation_deg) else round(al.rotation_deg, 3),
            "scale": None if al.sim3 is None else round(al.sim3.scale, 6),
            "reason": al.reason,
        }
        for c, (a, b), al in zip(chunks, ranges, alignments, strict=True)
    ]
    return models, counts, points, info


def _expand(
    models: list[Array], counts: list[Array], mapped: Array, n: int
) -> tuple[list[Array], list[Array]]:
    """Mapped-frame models and counts to every frame (:func:`~egoego_lib.slam.chunks.expand_strided`); an
    interpolated frame sees as many points as the fewer of its two neighbours."""
    out_T, out_c = [], []
    for T_sub, c_sub in zip(models, counts, strict=True):
        T, filled = expand_strided(T_sub, mapped, n)
        c = np.zeros(n, np.int64)
        c[mapped] = c_sub
        for a, b in itertools.pairwise(mapped):
            if filled[a + 1 : b].any():
                c[a + 1 : b] = min(int(c[a]), int(c[b]))
        out_T.append(T)
        out_c.append(c)
    return out_T, out_c


def _gather_points(
    points: list[tuple[int, Array, Array]], rank: dict[int, int], max_points: int = 20000
) -> tuple[Array, Array, Array]:
    """All kept models' points with their gauge (the model's rank), thinned to ``max_points``."""
    keep = [(rank[k], xyz, rgb) for k, xyz, rgb in points if k in rank and len(xyz)]
    if not keep:
        return np.zeros((0, 3), np.float32), np.zeros(0, np.int32), np.zeros((0, 3), np.uint8)
    xyz = np.concatenate([x for _, x, _ in keep]).astype(np.float32)
    rgb = np.concatenate([c for _, _, c in keep]).astype(np.uint8)
    gauge = np.concatenate([np.full(len(x), g, np.int32) for g, x, _ in keep])
    sel = np.linspace(0, len(xyz) - 1, min(len(xyz), max_points)).astype(int)
    return xyz[sel], gauge[sel], rgb[sel]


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

    def __init__(
        self, config: ColmapConfig | None = None, work_dir: str | Path | None = None, progress: bool = False
    ) -> None:
        """``work_dir``: keep the images, database and models there (default: a temporary folder, and a
        long video's chunks are deleted as they are done). ``progress``: a bar over a long video's chunks."""
        self.config = config or ColmapConfig()
        self.work_dir = None if work_dir is None else Path(work_dir)
        self.progress = progress

    def run(self, frames: UInt8[Array, "T H W 3"], K: Intrinsics, fps: float = FPS) -> SlamResult:
        check_frames(frames, source="colmap input")
        if self.work_dir is not None:
            self.work_dir.mkdir(parents=True, exist_ok=True)
            return self._run(np.asarray(frames), K, fps, self.work_dir)
        with tempfile.TemporaryDirectory(prefix="egoego_colmap_") as tmp:
            return self._run(np.asarray(frames), K, fps, Path(tmp))

    def _run(self, frames: Array, K: Intrinsics, fps: float, work: Path) -> SlamResult:
        import cv2

        cfg = self.config
        _silence(cfg.verbose)
        t_start = time.perf_counter()
        h, w = frames.shape[1:3]
        if (K.width, K.height) != (w, h):
            raise ValueError(f"intrinsics are for {K.width}x{K.height} images, frames are {w}x{h}")
        n = len(frames)
        mapped = np.arange(0, n, cfg.stride)
        if mapped[-1] != n - 1:
            mapped = np.append(mapped, n - 1)  # the last frame always gets its own pose
        scale = min(1.0, cfg.max_image_side / max(h, w))
        size = (round(w * scale), round(h * scale))
        if scale < 1.0:
            K = K.resized(*size)
        ranges = chunk_ranges(len(mapped), cfg.chunk_frames, cfg.chunk_overlap) if cfg.chunk_frames else None
        ranges = ranges or [(0, len(mapped))]
        timings: dict[str, float] = {}
        chunks: list[_Chunk] = []
        m = len(mapped)
        merger = ChunkMerger()
        for c, (a, b) in enumerate(self._progress(ranges)):
            sub = frames[mapped[a:b]]
            if scale < 1.0:
                sub = np.stack([cv2.resize(f, size, interpolation=cv2.INTER_AREA) for f in sub])
            chunk_work = work if len(ranges) == 1 else work / f"chunk_{c:03d}"
            mapper = cfg.mapper if len(ranges) == 1 else (cfg.chunk_mapper or cfg.mapper)
            chunk = self._reconstruct(sub, K, chunk_work, timings, mapper, chunked=len(ranges) > 1)
            if len(ranges) > 1:
                track = _main_track(chunk, a, m)
                joined = merger.trial(track)
                if joined.sim3 is None:
                    # It would start a new gauge: try the other mapper on the same matches, keep what joins.
                    other: Mapper = "global" if chunk.mapper == "incremental" else "incremental"
                    alt = self._reconstruct(sub, K, chunk_work, timings, other, chunked=True, matched=True)
                    alt_track = _main_track(alt, a, m)
                    alt_joined = merger.trial(alt_track)
                    if alt_joined.sim3 is not None:
                        alt.fallback = (alt.fallback or {}) | {"rejoined": f"{chunk.mapper} did not join"}
                        chunk, track, joined = alt, alt_track, alt_joined
                merger.add(track, (a, b), joined)
            chunks.append(chunk)
            if len(ranges) > 1 and self.work_dir is None:
                shutil.rmtree(chunk_work, ignore_errors=True)  # bounded disk: one chunk's images at a time
        models, counts, points, alignment_info = _assemble_chunks(chunks, ranges, m, merger)
        if cfg.stride > 1 or m != n:
            models, counts = _expand(models, counts, mapped, n)
        main = chunks[0]
        reproj_w = [(c.reprojection, c.main_frames) for c in chunks if c.reprojection is not None]
        reproj = (
            float(sum(r * k for r, k in reproj_w) / max(sum(k for _, k in reproj_w), 1)) if reproj_w else None
        )
        diagnostics: dict[str, Any] = {
            "mapper": main.mapper if len(chunks) == 1 else sorted({c.mapper for c in chunks}),
            "fallback": main.fallback if len(chunks) == 1 else [c.fallback for c in chunks],
            "models": main.models if len(chunks) == 1 else [c.models for c in chunks],
            "reprojection_error_px": reproj,
            "intrinsics_used": K.params(),
            "camera_params_after": main.camera_params,
            "image_scale": scale,
            "stride": cfg.stride,
            "mapped_frames": int(m),
            "config": asdict(cfg),
        }
        loose_note = None
        if len(ranges) > 1:
            diagnostics["chunks"] = alignment_info
            loose = [c["frames"] for c in alignment_info if c["loose"]]
            if loose:
                loose_note = (
                    f"{len(loose)} of {len(ranges)} chunks were joined loosely (their overlap with the previous "
                    f"chunk disagreed; mapped frames {loose[:6]}): the track may bend there"
                )
                warnings.warn(f"colmap: {loose_note}", SlamQualityWarning, stacklevel=3)
        timings["total"] = time.perf_counter() - t_start
        if not models:
            models, counts = [np.full((n, 4, 4), np.nan)], [np.zeros(n, np.int64)]
        result, order = build_result(
            models, self.name, fps, cfg.quality, reproj, counts, timings=timings, diagnostics=diagnostics
        )
        rank = {mdl: g for g, mdl in enumerate(order)}
        pts, pts_gauge, rgb = _gather_points(points, rank)
        extra = () if loose_note is None else (loose_note,)
        return replace(
            result, points=pts, points_gauge=pts_gauge, points_rgb=rgb, warnings=result.warnings + extra
        )

    def _progress(self, ranges: list[tuple[int, int]]):
        if len(ranges) == 1 or not self.progress:
            return ranges
        from egoego_lib.progress import tqdm

        return tqdm(ranges, desc="SLAM chunks", unit="chunk", leave=False)

    def _reconstruct(
        self,
        frames: Array,
        K: Intrinsics,
        work: Path,
        timings: dict[str, float],
        mapper: Mapper,
        chunked: bool = False,
        matched: bool = False,
    ) -> _Chunk:
        """Structure from motion on one chunk of frames (already at the mapping resolution); ``chunked``: a
        chunk of a long video (a jumping model is then mapped again with the other mapper); ``matched``: the
        features and matches of these frames are already in ``work`` (map only)."""
        import pycolmap

        cfg = self.config
        pycolmap.set_random_seed(cfg.seed)
        work.mkdir(parents=True, exist_ok=True)
        images, db = work / "images", work / "database.db"

        def tick(key: str, t0: float) -> None:
            timings[key] = timings.get(key, 0.0) + time.perf_counter() - t0

        if not matched:
            self._match(frames, K, images, db, tick)
        return self._map_chunk(len(frames), images, db, work, mapper, chunked, tick)

    def _match(self, frames: Array, K: Intrinsics, images: Path, db: Path, tick: Any) -> None:
        """Write the frames, extract SIFT features and match them sequentially into a fresh database."""
        import pycolmap

        cfg = self.config
        if db.exists():
            db.unlink()

        t0 = time.perf_counter()
        _write_frames(frames, images, cfg.num_threads)
        tick("write", t0)

        reader = pycolmap.ImageReaderOptions()
        reader.camera_model = cfg.camera_model
        reader.camera_params = (
            K.params()
            if cfg.camera_model == "PINHOLE"
            else ",".join(repr(float(v)) for v in ((K.fx * K.fy) ** 0.5, K.cx, K.cy, 0.0, 0.0))
        )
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
        tick("extract", t0)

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
        tick("match", t0)

    def _map_chunk(
        self, n: int, images: Path, db: Path, work: Path, mapper: Mapper, chunked: bool, tick: Any
    ) -> _Chunk:
        """Map a matched chunk of ``n`` frames (with the fallbacks of the module docstring)."""
        cfg = self.config
        t0 = time.perf_counter()
        recs = self._map(mapper, db, images, work / f"sparse_{mapper}")
        tick(f"map_{mapper}", t0)
        mapper_used: str = mapper
        fallback: dict[str, Any] | None = None
        best = max((r.num_reg_images() for r in recs), default=0)
        if mapper == "global" and cfg.fallback and best < cfg.fallback_below * n:
            t0 = time.perf_counter()
            alt = self._map("incremental", db, images, work / "sparse_incremental")
            tick("map_incremental", t0)
            alt_best = max((r.num_reg_images() for r in alt), default=0)
            fallback = {"global_registered": best, "incremental_registered": alt_best}
            if alt_best > best:
                recs, mapper_used = alt, "incremental"
            fallback["kept"] = mapper_used
        recs = sorted(recs, key=lambda r: -r.num_reg_images())
        poses = [reconstruction_poses(r, n) for r in recs]
        jumps = _chunk_jumps(poses, cfg.quality) if chunked else []
        best = recs[0].num_reg_images() if recs else 0
        tried = fallback is not None
        if chunked and not tried and (jumps or best < cfg.fallback_below * n):
            # A chunk of a long video that registers too little or whose main model jumps (a lost stretch
            # re-registered in the wrong place, seen with either mapper) would break the chain of similarity
            # fits: map it again with the other mapper and keep the result with fewer jumps, then more frames.
            other: Mapper = "global" if mapper_used == "incremental" else "incremental"
            t0 = time.perf_counter()
            alt = sorted(
                self._map(other, db, images, work / f"sparse_{other}"), key=lambda r: -r.num_reg_images()
            )
            tick(f"map_{other}", t0)
            alt_poses = [reconstruction_poses(r, n) for r in alt]
            alt_jumps = _chunk_jumps(alt_poses, cfg.quality)
            alt_best = alt[0].num_reg_images() if alt else 0
            fallback = {
                f"{mapper_used}_registered": best,
                f"{mapper_used}_jumps": len(jumps),
                f"{other}_registered": alt_best,
                f"{other}_jumps": len(alt_jumps),
            }
            if alt and (len(alt_jumps), -alt_best) < (len(jumps), -best):
                recs, poses, mapper_used = alt, alt_poses, other
            fallback["kept"] = mapper_used
        main = recs[0] if recs else None
        return _Chunk(
            poses=poses,
            counts=[points_per_frame(r, n) for r in recs],
            points=[_points([r]) for r in recs],
            reprojection=float(main.compute_mean_reprojection_error()) if main is not None else None,
            main_frames=int(main.num_reg_images()) if main is not None else 0,
            mapper=mapper_used,
            fallback=fallback,
            models=[int(r.num_reg_images()) for r in recs],
            camera_params=[np.asarray(r.cameras[next(iter(r.cameras))].params).tolist() for r in recs],
        )

    def _map(self, mapper: Mapper, db: Path, images: Path, out: Path) -> list[Any]:
        import pycolmap

        cfg = self.config
        out.mkdir(parents=True, exist_ok=True)
        refine_extra = cfg.refine_focal and cfg.camera_model != "PINHOLE"  # a radial model's k1, k2
        if mapper == "global":
            opts = pycolmap.GlobalPipelineOptions()
            opts.num_threads = cfg.num_threads
            opts.random_seed = cfg.seed
            opts.mapper.num_threads = cfg.num_threads
            opts.mapper.random_seed = cfg.seed
            ba = opts.mapper.bundle_adjustment
            ba.refine_focal_length = cfg.refine_focal  # off: known intrinsics stay frozen
            ba.refine_principal_point = False
            ba.refine_extra_params = refine_extra
            recs = pycolmap.global_mapping(db, images, out, opts)
        else:
            opts = pycolmap.IncrementalPipelineOptions()
            opts.num_threads = cfg.num_threads
            opts.random_seed = cfg.seed
            opts.ba_refine_focal_length = cfg.refine_focal
            opts.ba_refine_principal_point = False
            opts.ba_refine_extra_params = refine_extra
            opts.mapper.abs_pose_refine_focal_length = cfg.refine_focal
            opts.mapper.abs_pose_refine_extra_params = refine_extra
            opts.max_runtime_seconds = int(cfg.max_mapping_seconds)
            opts.ba_global_frames_ratio = cfg.global_ba_ratio
            opts.ba_global_points_ratio = cfg.global_ba_ratio
            recs = pycolmap.incremental_mapping(db, images, out, opts)
        return list(recs.values())
