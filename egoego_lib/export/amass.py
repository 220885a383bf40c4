"""AMASS-style SMPL-H parameters (``*_poses.npz``) from a clip.

Arrays (AMASS's names and layout):

- ``poses`` (T, 156) float64, SMPL-H axis-angle: ``[0:3]`` the root orientation (global pelvis rotation,
  z-up world), ``[3:66]`` the 21 other body joints' rotations local to their parents, ``[66:156]`` the 30
  hand joints, all zero (flat hands: the canonical body has none);
- ``trans`` (T, 3) metres, z-up world; ``betas`` (16,) zeros; ``dmpls`` (T, 8) zeros;
- ``mocap_framerate`` (the clip's fps), ``gender`` ``"neutral"``.

Conventions this assumes (what a reader must share to get our joints back):

- **Rest pose.** Every rotation is relative to the SMPL T-pose in the SMPL model frame (+x left, +y up,
  +z forward); ``poses[:, :3]`` takes the model frame into the z-up world, so a subject standing
  upright has root orientation ``R_WORLD_REST`` (90° about x), as in AMASS. Our canonical skeleton is
  the SMPL *neutral* mean shape, so with betas = 0 an SMPL-H body model reproduces the pose exactly and
  the joints to within its bone-length differences (millimetres to ~4 cm; README, "Body model").
- **Root offset.** SMPL rotates the body about its rest pelvis ``J0`` and then adds ``trans``, so the
  pelvis is at ``trans + J0`` with ``J0`` *unrotated* (the canonical rest pelvis,
  (-0.0018, -0.2233, 0.0282) m in world x, y, z). We write ``trans = pelvis - J0``, which our AMASS
  importer (and SMPL) inverts exactly. The official EgoEgo code takes the pelvis as ``trans`` alone:
  with it the body comes out shifted by ``-J0`` (22 cm along world +y, 2.8 cm down).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from egoego_lib.atomic import atomic_write
from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import NUM_JOINTS
from egoego_lib.export.common import check_clip
from egoego_lib.geometry.rotations import matrix_to_axis_angle
from egoego_lib.motion.clip import MotionClip, write_npz_deterministic

SMPLH_JOINTS = 52
"""22 body + 2 x 15 hand joints; ``poses`` has 3 numbers per joint."""
NUM_BETAS = 16
NUM_DMPLS = 8


def amass_arrays(clip: MotionClip) -> dict[str, np.ndarray]:
    """The AMASS arrays for a clip (module docstring)."""
    check_clip(clip)
    T = clip.num_frames
    local = clip.local_rotations()  # root: global; others: R_parentᵀ R_joint
    poses = np.zeros((T, 3 * SMPLH_JOINTS))
    poses[:, : 3 * NUM_JOINTS] = matrix_to_axis_angle(local).reshape(T, 3 * NUM_JOINTS)
    trans = clip.joints[:, 0].astype(np.float64) - canonical_skeleton().rest_joints[0]
    return {
        "poses": poses,
        "trans": trans,
        "betas": np.zeros(NUM_BETAS),
        "dmpls": np.zeros((T, NUM_DMPLS)),
        "mocap_framerate": np.float64(clip.fps),
        "gender": np.str_("neutral"),
    }


def write_amass(clip: MotionClip, path: str | Path) -> Path:
    """Write :func:`amass_arrays` as an npz atomically (byte-identical for identical clips)."""
    arrays = amass_arrays(clip)
    with atomic_write(path, "wb") as f:
        write_npz_deterministic(f, **arrays)
    return Path(path)
