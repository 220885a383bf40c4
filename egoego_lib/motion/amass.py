"""AMASS SMPL-H ``*_poses.npz`` by forward kinematics on the canonical skeleton.

No licensed body-model file is needed: the 22 body joints' axis-angle rotations (``poses[:, :66]``)
drive the canonical SMPL-22 skeleton, and the pelvis is ``trans`` + the canonical rest pelvis (SMPL
rotates the body about its rest pelvis, then adds ``trans``). The official release drops that
constant rest-pelvis offset (root = ``trans``); the floor shift applied on import removes its
vertical part anyway. With a user's SMPL-H model files and the ``smplx`` package, the subject's
own leg length (from ``betas``) sets the root-translation scale, as for the other importers;
without them the scale is 1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egoego_lib.body.kinematics import forward_kinematics
from egoego_lib.body.skeleton import Skeleton, canonical_skeleton
from egoego_lib.conventions import LEFT_LEG, NUM_JOINTS, RIGHT_LEG
from egoego_lib.errors import npz_problem
from egoego_lib.geometry.rotations import axis_angle_to_matrix
from egoego_lib.motion.clip import ClipError

FPS_KEYS = ("mocap_framerate", "mocap_frame_rate")


def is_amass(files: list[str]) -> bool:
    return "poses" in files and "trans" in files


def read_amass(path: str | Path) -> dict[str, np.ndarray | float]:
    """``poses`` (T, >= 66), ``trans`` (T, 3), ``fps``, and ``betas``/``gender`` when present."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            files = list(data.files)
            if not is_amass(files):
                raise ClipError(f"{path}: not an AMASS poses file (needs 'poses' and 'trans', has {files})")
            fps_key = next((k for k in FPS_KEYS if k in files), None)
            if fps_key is None:
                raise ClipError(f"{path}: no frame rate (expected one of {FPS_KEYS})")
            poses = np.asarray(data["poses"], dtype=np.float64)
            trans = np.asarray(data["trans"], dtype=np.float64)
            fps = float(data[fps_key])
            out: dict[str, np.ndarray | float] = {"poses": poses, "trans": trans, "fps": fps}
            if "betas" in files:
                out["betas"] = np.asarray(data["betas"], dtype=np.float64)
            if "gender" in files:
                out["gender"] = str(data["gender"])  # type: ignore[assignment]
    except ClipError:
        raise
    except (OSError, ValueError, EOFError) as e:
        raise ClipError(
            f"{path}: unreadable npz: {npz_problem(e, path)}: check the file (re-export it)"
        ) from None
    T = poses.shape[0] if poses.ndim == 2 else -1
    if poses.ndim != 2 or poses.shape[1] < 3 * NUM_JOINTS:
        raise ClipError(f"{path}: 'poses' must be (T, >= 66) axis-angle, got {poses.shape}")
    if trans.shape != (T, 3):
        raise ClipError(f"{path}: 'trans' must be ({T}, 3) to match 'poses', got {trans.shape}")
    if T == 0:
        raise ClipError(f"{path}: zero-length clip")
    if not (np.isfinite(poses).all() and np.isfinite(trans).all()):
        raise ClipError(f"{path}: NaN or Inf in poses/trans")
    if not (np.isfinite(fps) and fps > 0):
        raise ClipError(f"{path}: frame rate must be positive, got {fps}")
    return out


def amass_to_canonical(
    poses: np.ndarray, trans: np.ndarray, root_scale: float = 1.0, skeleton: Skeleton | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Canonical ``(joints (T,22,3), global rotations (T,22,3,3))`` at the source rate."""
    skel = skeleton or canonical_skeleton()
    T = len(poses)
    local = axis_angle_to_matrix(poses[:, : 3 * NUM_JOINTS].reshape(T, NUM_JOINTS, 3))
    root = trans * root_scale + skel.rest_joints[0]
    return forward_kinematics(local, root, skel)


def smplh_leg_length(betas: np.ndarray, gender: str, model_dir: str | Path) -> float:
    """The subject's rest leg length from their SMPL-H model (needs ``smplx`` and the user's model files)."""
    try:
        import smplx  # optional, user-supplied, licence-restricted model files
        import torch
    except ImportError as e:
        raise ClipError(
            "the smplx path needs `pip install smplx` and SMPL-H model files (--smplx-models)"
        ) from e
    g = gender if gender in ("male", "female", "neutral") else "neutral"
    model = smplx.create(
        str(model_dir), model_type="smplh", gender=g, num_betas=min(16, len(betas)), use_pca=False
    )
    with torch.no_grad():
        out = model(betas=torch.tensor(betas[None, : model.num_betas], dtype=torch.float32))
    J = out.joints[0, :NUM_JOINTS].numpy().astype(np.float64)
    legs = [
        np.linalg.norm(J[c[1]] - J[c[0]]) + np.linalg.norm(J[c[2]] - J[c[1]]) for c in (LEFT_LEG, RIGHT_LEG)
    ]
    return float(np.mean(legs))
