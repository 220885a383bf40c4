"""Box-and-arrow diagrams drawn with matplotlib: :func:`draw_diagram` for any :class:`Box` es and
:class:`Arrow` s (the pipeline of :mod:`egoego_lib.viz.overview`, the paper's Fig. 2), and the stage-2
denoiser of a trained run (the paper's Fig. 3) with its sizes read from the run's config."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

from egoego_lib.conventions import POSE_DIMS

if TYPE_CHECKING:
    from egoego_lib.models.diffusion import DiffusionModelConfig

_INPUT = "#e4f2df"
_NET = "#dbe9f6"
_OUT = "#fde2c8"


@dataclass(frozen=True)
class Box:
    """One box: its text, the notebook that builds it (``None``: an input or output), centre and size."""

    key: str
    text: str
    notebook: str | None
    x: float
    y: float
    color: str = "white"
    w: float = 1.9
    h: float = 0.95


@dataclass(frozen=True)
class Arrow:
    """An arrow from box ``src`` to box ``dst``, with a label and a bend (``rad``, 0 = straight)."""

    src: str
    dst: str
    label: str = ""
    rad: float = 0.0
    style: str = "-|>"
    at: tuple[float, float] | None = None
    """Where the label goes (default: just above the arrow's midpoint)."""


def _anchor(box: Box, towards: Box) -> tuple[float, float]:
    """Where an arrow leaves / enters ``box``: the middle of a side facing ``towards`` (left or right when
    the boxes do not overlap horizontally, else top or bottom)."""
    dx, dy = towards.x - box.x, towards.y - box.y
    if abs(dx) > (box.w + towards.w) / 2:
        return box.x + (box.w / 2 if dx > 0 else -box.w / 2), box.y
    return box.x, box.y + (box.h / 2 if dy > 0 else -box.h / 2)


def draw_diagram(ax: Axes, boxes: Sequence[Box], arrows: Sequence[Arrow], fontsize: float = 8) -> None:
    """Draw ``boxes`` (rounded, filled with their colour) and ``arrows`` between them on ``ax`` (data
    coordinates; the caller sets the limits). A box's ``notebook`` tag, if any, goes at its top-left; a bent
    arrow (``rad`` != 0) leaves its source's top and lands on its target's top."""
    by_key = {b.key: b for b in boxes}
    missing = {k for a in arrows for k in (a.src, a.dst)} - set(by_key)
    if missing:
        raise ValueError(f"arrows name boxes that do not exist: {sorted(missing)}")
    for a in arrows:
        src, dst = by_key[a.src], by_key[a.dst]
        start, end = _anchor(src, dst), _anchor(dst, src)
        if a.rad:  # a bent arrow leaves from the top and lands on the top
            start, end = (src.x, src.y + src.h / 2), (dst.x, dst.y + dst.h / 2)
        ax.add_patch(
            FancyArrowPatch(
                start,
                end,
                arrowstyle=a.style,
                mutation_scale=12,
                lw=1.2,
                color="0.25",
                connectionstyle=f"arc3,rad={a.rad}",
                shrinkA=2,
                shrinkB=2,
            )
        )
        if a.label:
            mx, my = a.at or ((start[0] + end[0]) / 2, (start[1] + end[1]) / 2 + 0.06)
            ax.text(mx, my, a.label, ha="center", va="bottom", fontsize=fontsize - 1, color="0.2")
    for b in boxes:
        ax.add_patch(
            FancyBboxPatch(
                (b.x - b.w / 2, b.y - b.h / 2),
                b.w,
                b.h,
                boxstyle="round,pad=0.02,rounding_size=0.08",
                fc=b.color,
                ec="0.2",
                lw=1.0,
            )
        )
        ax.text(b.x, b.y, b.text, ha="center", va="center", fontsize=fontsize)
        if b.notebook is not None:
            ax.text(
                b.x - b.w / 2 + 0.02,
                b.y + b.h / 2 - 0.02,
                b.notebook,
                ha="center",
                va="center",
                fontsize=fontsize,
                fontweight="bold",
                color="white",
                bbox={"boxstyle": "round,pad=0.2", "fc": "black", "ec": "black"},
            )


def denoiser_figure(config: DiffusionModelConfig, window: int = 120) -> Figure:
    """The head-conditioned denoiser as built from ``config``: what goes in per frame, the step token, the
    attention stack and what comes out, with the run's sizes in the boxes."""
    d = config.denoiser
    official = d.cond_dims == POSE_DIMS
    v = config.diffusion.parameterization == "v"
    cond = (
        f"condition: {window} x {d.cond_dims}\nclean head dims, noise elsewhere"
        if official
        else f"head condition: {window} x {d.cond_dims}\n(displacement, height,\nvelocity, 6D rotation, ang. vel.)"
    )
    boxes = [
        Box("xt", f"noisy body x_t\n{window} x {POSE_DIMS}", None, 1.2, 3.3, _INPUT, w=2.0, h=0.8),
        Box("cond", cond, None, 1.2, 1.7, _INPUT, w=2.0, h=1.1),
        Box("t", "diffusion step t\nsinusoid(64) -> MLP", None, 1.2, 0.4, _INPUT, w=2.0, h=0.7),
        Box("cat", f"concatenate per frame\nLinear -> {d.d_model}", None, 4.0, 2.5, _NET, w=2.1, h=0.8),
        Box("tok", f"step as token 0,\n+ positions 1..{window + 1}", None, 4.0, 0.9, _NET, w=2.1, h=0.8),
        Box(
            "stack",
            f"{d.n_layers} self-attention layers\n{d.n_heads} heads x {d.d_k}, d_model {d.d_model}\n"
            f"feed-forward {d.d_ff}\n(every frame sees every frame)",
            None,
            6.9,
            1.7,
            _NET,
            w=2.3,
            h=1.5,
        ),
        Box(
            "out",
            f"Linear -> {POSE_DIMS}, token 0 dropped\n"
            + ("v, then x0 = sqrt(a) x_t - sqrt(1-a) v" if v else "x0 directly"),
            None,
            9.9,
            1.7,
            _OUT,
            w=2.5,
            h=0.9,
        ),
    ]
    arrows = [
        Arrow("xt", "cat"),
        Arrow("cond", "cat"),
        Arrow("t", "tok"),
        Arrow("cat", "tok"),
        Arrow("tok", "stack"),
        Arrow("stack", "out"),
    ]
    if d.cond_encoder:
        boxes.append(
            Box(
                "mlp",
                f"condition MLP (GELU)\n-> {d.d_model}",
                None,
                4.0,
                3.9,
                _NET,
                w=2.1,
                h=0.8,
            )
        )
        arrows += [Arrow("cond", "mlp"), Arrow("mlp", "cat", "added", at=(4.45, 3.15))]
    fig = Figure(figsize=(12, 4.2))
    ax = fig.add_axes((0, 0, 1, 0.9))
    ax.set(xlim=(0, 11.3), ylim=(-0.1, 4.5))
    ax.axis("off")
    draw_diagram(ax, boxes, arrows)
    kind = "official (the release)" if official else "head_relative (default)"
    fig.suptitle(f"The denoiser of a {kind} run: predicts the clean window from a noisy one", fontsize=10)
    return fig


__all__ = ["Arrow", "Box", "denoiser_figure", "draw_diagram"]
