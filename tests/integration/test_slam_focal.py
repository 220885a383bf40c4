"""A video without intrinsics: the focal length (and radial distortion) are estimated by SLAM
self-calibration, within 5 % of the truth on a rendered walk, pinhole or barrel-distorted."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import tyro

from egoego_lib.render.camera import HeadCamera
from egoego_lib.render.io import write_video
from egoego_lib.slam.command import slam_command
from egoego_lib.slam.inputs import FocalEstimateWarning, load_input
from egoego_lib.slam.intrinsics import Intrinsics, IntrinsicsError
from egoego_lib.slam.lens import Lens, distort_frames
from tests.integration.test_slam_colmap import render_walk

SIZE = 224
TRUE = Intrinsics.from_fov(90.0, SIZE, SIZE)
BARREL = Lens("opencv", (-0.3, 0.08, 0.0, 0.0))


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    """The walk through a 90-degree camera as a plain pinhole video and through a barrel lens."""
    folder = tmp_path_factory.mktemp("focal")
    wide = Intrinsics.from_fov(130.0, 2 * SIZE, 2 * SIZE)
    rgb, _ = render_walk(90, 90, HeadCamera(2 * SIZE, 2 * SIZE, 130.0))
    out = {}
    for name, lens in (("pinhole", Lens("pinhole")), ("barrel", BARREL)):
        out[name] = write_video(folder / f"{name}.mp4", distort_frames(rgb, wide, TRUE, lens))
    return out


def test_a_video_without_intrinsics_gets_its_focal_estimated(videos, tmp_path):
    out = tmp_path / "t.npz"
    with pytest.warns(FocalEstimateWarning, match="estimated by SLAM self-calibration"):
        assert tyro.cli(slam_command, args=[str(videos["pinhole"]), "--out", str(out)]) == 0
    summary = json.loads(out.with_suffix(".json").read_text())
    est = summary["focal_estimate"]
    assert abs(est["fx"] / TRUE.fx - 1) < 0.05, est  # measured: +2.4 %
    assert summary["intrinsics"].startswith(repr(est["fx"])) and summary["lens"] is None  # not distorted


def test_a_distorted_video_without_intrinsics_is_calibrated_and_undistorted(videos):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        inp = load_input(videos["barrel"])
    assert any(issubclass(w.category, FocalEstimateWarning) for w in caught)
    est = inp.focal_estimate
    assert abs(est["fx"] / TRUE.fx - 1) < 0.05, est  # measured: +1.9 % (a pinhole model: +66 %)
    assert abs(est["k1"] - BARREL.coeffs[0]) < 0.05 and abs(est["k2"] - BARREL.coeffs[1]) < 0.05, est
    assert inp.lens is not None and inp.lens.startswith("opencv:")  # the frames were undistorted with it
    assert inp.recorded_intrinsics is not None and inp.recorded_intrinsics.fx == est["fx"]
    assert any("self-calibration" in n for n in inp.notes)


def test_no_estimate_where_it_cannot_be_made(videos, tmp_path):
    with pytest.raises(IntrinsicsError, match="needs the intrinsics its coefficients belong to"):
        load_input(videos["barrel"], lens=BARREL.spec())
    with pytest.raises(IntrinsicsError, match=r"pass --intrinsics fx,fy,cx,cy .* or --fov"):
        load_input(videos["pinhole"], estimate_focal=False)
    short = write_video(tmp_path / "short.mp4", np.full((8, 64, 64, 3), 128, np.uint8))
    with pytest.raises(IntrinsicsError, match="too few to estimate the focal length"):
        load_input(short)
