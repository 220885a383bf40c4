"""torch twins of the rotation conversions that models need inside autograd (6D, quaternions).

Same conventions and formulas as :mod:`egoego_lib.geometry.rotations`; tests check they agree.
"""

from __future__ import annotations

import torch
from jaxtyping import Float
from torch import Tensor


def matrix_to_rot6d(R: Float[Tensor, "... 3 3"]) -> Float[Tensor, "... 6"]:
    return R[..., :2, :].reshape(*R.shape[:-2], 6)


def rot6d_to_matrix(d6: Float[Tensor, "... 6"]) -> Float[Tensor, "... 3 3"]:
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = torch.nn.functional.normalize(a1, dim=-1)
    b2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = torch.nn.functional.normalize(b2, dim=-1)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack((b1, b2, b3), dim=-2)


def quat_to_matrix(q: Float[Tensor, "... 4"]) -> Float[Tensor, "... 3 3"]:
    """wxyz quaternion (normalised here) to matrix."""
    q = torch.nn.functional.normalize(q, dim=-1)
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        (
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ),
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)


def quat_multiply(a: Float[Tensor, "... 4"], b: Float[Tensor, "... 4"]) -> Float[Tensor, "... 4"]:
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        dim=-1,
    )


def axis_angle_to_quat(aa: Float[Tensor, "... 3"]) -> Float[Tensor, "... 4"]:
    """Exponential map, stable near zero (Taylor expansion of sin(θ/2)/θ)."""
    theta = aa.norm(dim=-1, keepdim=True)
    half = theta / 2
    small = theta < 1e-6
    k = torch.where(
        small, 0.5 - theta**2 / 48, torch.sin(half) / torch.where(small, torch.ones_like(theta), theta)
    )
    return torch.cat((torch.cos(half), aa * k), dim=-1)
