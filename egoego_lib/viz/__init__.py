"""Figures, skeleton videos (matplotlib) and offline 3D skeleton pages (serverless meshcat HTML)."""

from egoego_lib.viz.meshcat_html import MeshcatRecorder, skeleton_animation_html, skeleton_scene
from egoego_lib.viz.skeleton import (
    SkeletonArtists,
    animate_clips,
    plot_skeleton,
    plot_trajectories,
    update_skeleton,
)

__all__ = [
    "MeshcatRecorder",
    "SkeletonArtists",
    "animate_clips",
    "plot_skeleton",
    "plot_trajectories",
    "skeleton_animation_html",
    "skeleton_scene",
    "update_skeleton",
]
