"""Scenes for ARES-style synthesis: procedural textured rooms, mesh scenes from files, signed
distance, the capsule body and the placement + penetration filter."""

from egoego_lib.scene.base import FloorGrid, Scene, SceneError, SceneMesh
from egoego_lib.scene.body import BodyPoints, capsule_body, capsule_segments
from egoego_lib.scene.mesh_scene import SCENE_SUFFIXES, load_scene_file
from egoego_lib.scene.placement import Cut, Placement, PlacementConfig, Placer, cut_sequence, motion_windows
from egoego_lib.scene.procedural import ProceduralSceneConfig, make_procedural_scene
from egoego_lib.scene.sdf import BoxRoomSDF, MeshSDF, SignedDistance, box_sdf

__all__ = [
    "SCENE_SUFFIXES",
    "BodyPoints",
    "BoxRoomSDF",
    "Cut",
    "FloorGrid",
    "MeshSDF",
    "Placement",
    "PlacementConfig",
    "Placer",
    "ProceduralSceneConfig",
    "Scene",
    "SceneError",
    "SceneMesh",
    "SignedDistance",
    "box_sdf",
    "capsule_body",
    "capsule_segments",
    "cut_sequence",
    "load_scene_file",
    "make_procedural_scene",
    "motion_windows",
]
