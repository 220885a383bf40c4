"""``--stage2 release``: Tables 1 and 5 from the release's stage 2 end to end (DDPM over all steps, windows of
120 with a 10-frame prefix written back after every step, stride 110, the official representation), labelled
as such; the workbook's stage 2 is labelled as what it is."""

from __future__ import annotations

import inspect

from egoego_lib.eval.pipeline import (
    Stage2Options,
    evaluate_pipeline_command,
    release_stage2_options,
    stage2_label,
)
from egoego_lib.models import model_preset
from egoego_lib.pipeline.stage2 import window_starts
from egoego_lib.train.config import ares_tiny_test_clips, video_stage2_config
from egoego_lib.train.data import source_paths


def test_release_options_are_the_releases_sampling_and_stitching():
    o = release_stage2_options()
    assert o.sampler.method == "ddpm" and o.sampler.prefix == "clean"
    assert (o.window, o.overlap, o.blend, o.stride) == (120, 10, 0, 110)
    assert o.foot_lock == "off" and o.joints == "fk"
    assert window_starts(250, o.window, o.overlap + o.blend) == [0, 110, 220]


def test_labels_say_which_stage2_made_the_numbers():
    release = stage2_label(release_stage2_options(), "official")
    assert release.startswith("DDPM-1000") and "stride 110" in release and "the release's stage 2" in release
    # the release's sampling on the head-relative model, or the workbook default, is not the release
    assert "the release's" not in stage2_label(release_stage2_options(), "head_relative")
    default = stage2_label(Stage2Options(), "head_relative")
    assert default.startswith("DDIM-50") and "cross-fade 10" in default and "stride 100" in default
    assert "the release's" not in default


def test_release_model_is_official_and_holds_out_the_test_motions():
    cfg = video_stage2_config("tiny", "official")
    assert cfg.data.representation == "official"
    assert cfg.model == model_preset(
        "diffusion", "tiny", "official", 0.0
    )  # the release's x0, no velocity loss
    assert cfg.model.diffusion.timesteps == 1000 and cfg.model.diffusion.parameterization == "x0"
    assert not {p.stem for p in source_paths(cfg.data)} & set(ares_tiny_test_clips())
    assert video_stage2_config("tiny").data.representation == "head_relative"


def test_the_cli_offers_both():
    param = inspect.signature(evaluate_pipeline_command).parameters["stage2"]
    assert param.default == "workbook"
