"""Head camera model, headless OpenGL rendering (moderngl + EGL), ground-truth flow, video and
depth files, and third-person previews. OpenGL is only imported when a renderer is created."""

from egoego_lib.render.camera import T_HEAD_CAM, HeadCamera, camera_poses, gl_view, head_poses, look_at
from egoego_lib.render.flow import flow_from_depth, flow_sequence
from egoego_lib.render.gl import Renderer
from egoego_lib.render.io import VideoWriter, load_depth, read_video, save_depth, write_video
from egoego_lib.render.preview import image_grid, render_preview, save_png

__all__ = [
    "T_HEAD_CAM",
    "HeadCamera",
    "Renderer",
    "VideoWriter",
    "camera_poses",
    "flow_from_depth",
    "flow_sequence",
    "gl_view",
    "head_poses",
    "image_grid",
    "load_depth",
    "look_at",
    "read_video",
    "render_preview",
    "save_depth",
    "save_png",
    "write_video",
]
