"""The DROID-SLAM adapter against a stand-in ``droid`` module: what it passes must be what DROID-SLAM's
own ``demo.py`` passes (``droid.track(t, image[None], intrinsics=...)`` with a (1, 3, H, W) uint8 BGR
image cropped to a multiple of 8 and float32 ``[fx, fy, cx, cy]`` scaled to it; the same stream again to
``terminate``), and what it returns must be read as DROID's camera -> world ``[t, q_xyzw]`` rows."""

from __future__ import annotations

import sys
import types
from typing import ClassVar

import numpy as np
import pytest
import torch

from egoego_lib.slam import DroidSlamBackend
from egoego_lib.slam.droid import DroidConfig
from egoego_lib.slam.intrinsics import Intrinsics


class StandInDroid:
    """Records every call the adapter makes."""

    instances: ClassVar[list[StandInDroid]] = []

    def __init__(self, args):
        self.args = args
        self.tracked: list[tuple[int, torch.Tensor, torch.Tensor]] = []
        StandInDroid.instances.append(self)

    def track(self, t, image, intrinsics=None):
        self.tracked.append((t, image, intrinsics))

    def terminate(self, stream):
        self.terminated = list(stream)
        T = len(self.terminated)
        traj = np.zeros((T, 7), dtype=np.float32)
        traj[:, 0] = np.arange(T) * 0.1  # walks along x
        traj[:, 3:] = [0.0, 0.0, np.sin(0.25), np.cos(0.25)]  # 30 degrees about z, scalar last
        return traj


@pytest.fixture
def droid_module(monkeypatch, tmp_path):
    module = types.ModuleType("droid")
    module.Droid = StandInDroid  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "droid", module)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    StandInDroid.instances.clear()
    weights = tmp_path / "droid.pth"
    weights.write_bytes(b"stand-in")
    return weights


def frames_with_colour(T: int, h: int, w: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    f = rng.integers(0, 255, (T, h, w, 3), dtype=np.uint8)
    f[..., 0] = 200  # red in RGB: must arrive as the last (BGR) channel
    f[..., 2] = 10
    return f


def test_the_adapter_feeds_droid_as_its_demo_does(droid_module):
    T, h, w = 5, 240, 320
    K = Intrinsics(fx=200.0, fy=210.0, cx=159.5, cy=119.5, width=w, height=h)
    result = DroidSlamBackend(DroidConfig(weights=str(droid_module))).run(frames_with_colour(T, h, w), K)
    (droid,) = StandInDroid.instances
    k = np.sqrt(384 * 512 / (h * w))
    h1, w1 = int(h * k), int(w * k)
    H, W = h1 - h1 % 8, w1 - w1 % 8
    assert droid.args.image_size == [H, W] and droid.args.stereo is False and droid.args.disable_vis
    assert [t for t, _, _ in droid.tracked] == list(range(T))
    for _, image, intrinsics in droid.tracked:
        assert isinstance(image, torch.Tensor) and image.shape == (1, 3, H, W) and image.dtype == torch.uint8
        assert image[0, 2].float().mean() > 190 and image[0, 0].float().mean() < 20  # BGR: red is channel 2
        assert intrinsics.dtype == torch.float32 and intrinsics.shape == (4,)
        np.testing.assert_allclose(
            intrinsics.numpy(), [200 * w1 / w, 210 * h1 / h, 159.5 * w1 / w, 119.5 * h1 / h], rtol=1e-6
        )
    assert len(droid.terminated) == T and droid.terminated[0][1].shape == (1, 3, H, W)
    # DROID's rows are camera -> world, quaternion scalar last
    poses = result.T_slam_cam
    assert poses.shape == (T, 4, 4)
    np.testing.assert_allclose(poses[:, 0, 3], np.arange(T) * 0.1, atol=1e-6)
    c, s = np.cos(0.5), np.sin(0.5)
    np.testing.assert_allclose(poses[0, :3, :3], [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-6)


def test_a_trajectory_of_the_wrong_length_is_an_error(droid_module, monkeypatch):
    monkeypatch.setattr(StandInDroid, "terminate", lambda self, stream: np.zeros((2, 7)))
    K = Intrinsics(fx=50.0, fy=50.0, cx=31.5, cy=23.5, width=64, height=48)
    with pytest.raises(RuntimeError, match=r"\(2, 7\) trajectory for 4 frames"):
        DroidSlamBackend(DroidConfig(weights=str(droid_module))).run(frames_with_colour(4, 48, 64), K)
