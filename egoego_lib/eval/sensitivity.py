"""How each metric responds to one controlled perturbation of a clip (for teaching and sanity checks)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from egoego_lib.eval.metrics import evaluate_motion
from egoego_lib.motion.augment import Perturbation, perturb
from egoego_lib.motion.clip import MotionClip


def evaluate_perturbed(clip: MotionClip, perturbation: Perturbation) -> dict[str, float]:
    """All metrics of the perturbed clip against the clip itself. FS is taken against the clip's known floor
    (z = 0; no perturbation moves it) so that a sweep shows the sliding alone: the release's floor estimate
    on a prediction (what the benchmarks use) looks for static toes, which a drift removes, and then
    jumps between clusters of toe heights."""
    pred = perturb(clip, perturbation)
    return evaluate_motion(
        pred.joints, pred.rotations, clip.joints, clip.rotations, floor_height_pred=0.0, fps=clip.fps
    )


def sweep(clip: MotionClip, knob: str, values: Sequence[float], seed: int = 0) -> list[dict[str, float]]:
    """Metrics for each value of one :class:`Perturbation` field (the others left at zero)."""
    if knob not in {f.name for f in dataclasses.fields(Perturbation)} - {"seed"}:
        raise ValueError(f"unknown perturbation {knob!r}; choose from the fields of Perturbation")
    return [
        {knob: float(v), **evaluate_perturbed(clip, Perturbation(seed=seed, **{knob: v}))} for v in values
    ]
