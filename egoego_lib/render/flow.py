"""Ground-truth optical flow of a static scene from depth and camera poses.

Forward flow from frame t to t + 1: every pixel of frame t is lifted to 3D with its depth
(``X_cam_t = z K^-1 [u, v, 1]``), moved into camera t + 1 (``T_cam1_world @ T_world_cam0``) and
projected with K. The flow is the displacement in OpenCV pixel coordinates (``flow[..., 0]`` = du,
``flow[..., 1]`` = dv), the layout of ``cv2.calcOpticalFlow*``. Pixels without depth, or landing
behind camera t + 1, are NaN. Occlusions are not detected: a pixel hidden in frame t + 1 still
gets the flow of its surface point.
"""

from __future__ import annotations

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import assert_shape
from egoego_lib.geometry.transforms import invert_transform

Array = np.ndarray


def flow_from_depth(
    depth0: Float[Array, "H W"],
    T_world_cam0: Float[Array, "4 4"],
    T_world_cam1: Float[Array, "4 4"],
    K: Float[Array, "3 3"],
) -> Float[Array, "H W 2"]:
    """Forward flow (du, dv) of frame 0's pixels into frame 1; NaN where undefined."""
    depth0 = np.asarray(depth0, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    assert_shape("K", K, (3, 3))
    h, w = depth0.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    x = (u - K[0, 2]) / K[0, 0] * depth0
    y = (v - K[1, 2]) / K[1, 1] * depth0
    p0 = np.stack([x, y, depth0], axis=-1)
    T_10 = invert_transform(np.asarray(T_world_cam1, dtype=np.float64)) @ np.asarray(
        T_world_cam0, dtype=np.float64
    )
    p1 = p0 @ T_10[:3, :3].T + T_10[:3, 3]
    z1 = p1[..., 2]
    valid = (depth0 > 0) & (z1 > 1e-6)
    z1 = np.where(valid, z1, 1.0)
    u1 = K[0, 0] * p1[..., 0] / z1 + K[0, 2]
    v1 = K[1, 1] * p1[..., 1] / z1 + K[1, 2]
    flow = np.stack([u1 - u, v1 - v], axis=-1)
    flow[~valid] = np.nan
    return flow.astype(np.float32)


def flow_sequence(
    depth: Float[Array, "T H W"], T_world_cam: Float[Array, "T 4 4"], K: Float[Array, "3 3"]
) -> Float[Array, "T-1 H W 2"]:
    """Forward flow between every pair of consecutive frames."""
    depth = np.asarray(depth)
    assert_shape("T_world_cam", np.asarray(T_world_cam), (len(depth), 4, 4))
    if len(depth) < 2:
        return np.zeros((0, *depth.shape[1:], 2), np.float32)
    return np.stack(
        [flow_from_depth(depth[t], T_world_cam[t], T_world_cam[t + 1], K) for t in range(len(depth) - 1)]
    )
