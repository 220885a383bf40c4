"""Headless OpenGL renderer (moderngl, standalone EGL context): textured RGB and metric depth.

One program draws everything: ``texture(atlas, uv) * colour`` (optionally replaced by a solid 3D
noise for untextured file geometry), Lambert plus ambient shading from a fixed directional light.
Overlays for previews (capsules, lines) reuse the program with a flat colour.

The context, program and framebuffer are created once and reused for every frame; a scene is
uploaded once (:meth:`Renderer.set_scene`). Frames are rendered into tiles of one larger
framebuffer and read back together, which amortises llvmpipe's per-readback synchronisation.

Threads: Mesa's llvmpipe rasteriser uses ``LP_NUM_THREADS`` threads (default: the number of
cores), read when the context is created. 224x224 frames are cheap enough that one thread is
enough (bench/bench_synth.py, 2 cores: about 730 frames/s with 1 thread, 800-1050 with 2); set
``LP_NUM_THREADS=1`` when rendering next to training or video encoding (``reference/TOOLCHAIN.md``
section 10).

Speed notes (measured with the benchmark): the plain shader has no ``discard`` (a discard turns
off llvmpipe's early depth test and halved the frame rate); anisotropic filtering 4x cost about
40 %, so it is off by default. Frames depend on the tile layout by at most one colour level
(fixed-point rounding of window coordinates), so a dataset is always rendered with one setting.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from jaxtyping import Float

from egoego_lib.render.camera import HeadCamera, gl_view
from egoego_lib.scene.base import SceneMesh

Array = np.ndarray

_VERTEX = """
#version 330
uniform mat4 u_mvp;
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in vec4 in_color;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
out vec4 v_color;
void main() {
    gl_Position = u_mvp * vec4(in_pos, 1.0);
    v_pos = in_pos;
    v_normal = in_normal;
    v_uv = in_uv;
    v_color = in_color;
}
"""

_FRAGMENT = """
uniform sampler2D u_atlas;
uniform vec3 u_light;
uniform float u_ambient;
uniform vec4 u_flat;      // rgb, weight (1 = ignore texture)
uniform float u_unlit;    // 1 = no shading (lines)
uniform float u_clip_z;   // discard fragments above this world height (cut-away previews)
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_color;
out vec4 f_color;

#ifdef SOLID
uint hash3(uvec3 v) {  // pcg3d
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    return v.x ^ v.y ^ v.z;
}
float corner(ivec3 i) { return float(hash3(uvec3(i)) & 0xFFFFu) / 65535.0; }
float vnoise(vec3 p) {
    ivec3 i = ivec3(floor(p));
    vec3 f = fract(p);
    f = f * f * (3.0 - 2.0 * f);
    float x00 = mix(corner(i), corner(i + ivec3(1, 0, 0)), f.x);
    float x10 = mix(corner(i + ivec3(0, 1, 0)), corner(i + ivec3(1, 1, 0)), f.x);
    float x01 = mix(corner(i + ivec3(0, 0, 1)), corner(i + ivec3(1, 0, 1)), f.x);
    float x11 = mix(corner(i + ivec3(0, 1, 1)), corner(i + ivec3(1, 1, 1)), f.x);
    return mix(mix(x00, x10, f.y), mix(x01, x11, f.y), f.z);
}
vec3 solid(vec3 p, vec3 base) {
    float n = 0.5 * vnoise(p * 2.0) + 0.3 * vnoise(p * 7.0 + 11.0) + 0.2 * vnoise(p * 23.0 + 37.0);
    vec3 tint = vec3(vnoise(p * 3.0 + 101.0), vnoise(p * 3.0 + 211.0), vnoise(p * 3.0 + 307.0));
    return base * mix(0.35, 1.2, n) * mix(vec3(0.75), vec3(1.25), tint);
}
#endif
void main() {
#ifdef CLIP
    if (v_pos.z > u_clip_z) discard;
#endif
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    vec3 tex = texture(u_atlas, v_uv).rgb * v_color.rgb;
#ifdef SOLID
    if (v_color.a > 0.0) tex = mix(tex, solid(v_pos, v_color.rgb), v_color.a);
#endif
    vec3 base = mix(tex, u_flat.rgb, u_flat.a);
    float shade = mix(u_ambient + (1.0 - u_ambient) * max(dot(n, u_light), 0.0), 1.0, u_unlit);
    f_color = vec4(base * shade, 1.0);
}
"""

LIGHT_DIR = np.array([0.35, 0.55, 1.0]) / np.linalg.norm([0.35, 0.55, 1.0])
"""World direction towards the light: walls of different orientation get different brightness."""


class Renderer:
    """Renders one uploaded scene from many poses of one :class:`HeadCamera`.

    Args:
        camera: intrinsics and image size.
        tiles: frames drawn into one framebuffer (a square grid of tiles) per readback.
        anisotropy: anisotropic texture filtering (1 = off). Sharper floors at grazing angles,
            at a cost on llvmpipe (measured in bench/bench_synth.py).
    """

    def __init__(self, camera: HeadCamera, tiles: int = 4, anisotropy: float = 1.0) -> None:
        import moderngl  # imported here so that importing the package needs no OpenGL

        self.camera = camera
        self._mgl = moderngl
        try:
            self.ctx = moderngl.create_context(standalone=True, backend="egl")  # pyright: ignore[reportArgumentType]
        except Exception as e:  # moderngl raises plain Exceptions for a missing EGL
            raise RuntimeError(
                f"could not create a headless EGL OpenGL context ({e}); Mesa's libEGL (llvmpipe) is needed: "
                "on Debian/Ubuntu install libegl1 and libegl-mesa0 (no display or GPU is required)"
            ) from e
        self._programs: dict[tuple[bool, bool], Any] = {}  # moderngl.Program (imported lazily)
        self.tiles = max(1, int(tiles))
        self._grid = int(np.ceil(np.sqrt(self.tiles)))
        w, h = camera.width, camera.height
        self._color = self.ctx.texture((w * self._grid, h * self._grid), 3)
        self._depth = self.ctx.depth_texture((w * self._grid, h * self._grid))
        self.fbo = self.ctx.framebuffer(color_attachments=[self._color], depth_attachment=self._depth)
        self.anisotropy = float(anisotropy)
        self._scene_vao: Any = None
        self._scene_prog: Any = None
        self._scene_buffers: list[Any] = []
        self._atlas: Any = None
        self.double_sided = False
        self.background = (0.0, 0.0, 0.0)

    def program(self, solid: bool = False, clip: bool = False) -> Any:
        """The shader program variant (solid noise and/or cut-away discard compiled in or out).

        The plain variant has no ``discard``, which keeps llvmpipe's early depth test.
        """
        key = (bool(solid), bool(clip))
        if key not in self._programs:
            defines = "".join(
                f"#define {name}\n" for name, on in zip(("SOLID", "CLIP"), key, strict=True) if on
            )
            prog: Any = self.ctx.program(
                vertex_shader=_VERTEX, fragment_shader="#version 330\n" + defines + _FRAGMENT
            )
            for name, value in (
                ("u_light", tuple(LIGHT_DIR)),
                ("u_ambient", 0.55),
                ("u_flat", (0.0, 0.0, 0.0, 0.0)),
                ("u_unlit", 0.0),
                ("u_clip_z", 1e9),
            ):
                if name in prog:
                    prog[name].value = value
            self._programs[key] = prog
        return self._programs[key]

    def activate(self) -> None:
        """Make this renderer's context current. Every public drawing call does it first, so several
        renderers (a head camera and a preview) can be used in turn in one process."""
        self.ctx.__enter__()  # moderngl's "with ctx:" entry = eglMakeCurrent; no matching exit needed

    # --- resources -------------------------------------------------------------------------
    def set_scene(self, mesh: SceneMesh, clip_z: float | None = None) -> None:
        """Upload a scene's geometry and atlas (replacing the previous scene).

        ``clip_z``: discard everything above this height (cut-away views from outside the room).
        """
        self.activate()
        self._release_scene()
        mgl = self._mgl
        prog = self.program(solid=bool(mesh.colors[:, 3].max(initial=0.0) > 0), clip=clip_z is not None)
        if clip_z is not None:
            prog["u_clip_z"].value = float(clip_z)
        vbo = self.ctx.buffer(mesh.vertex_data().astype("f4").tobytes())
        ibo = self.ctx.buffer(mesh.faces.astype("i4").tobytes())
        self._scene_vao = self.ctx.vertex_array(
            prog, [(vbo, "3f 3f 2f 4f", "in_pos", "in_normal", "in_uv", "in_color")], index_buffer=ibo
        )
        atlas = np.ascontiguousarray(mesh.atlas)
        tex = self.ctx.texture((atlas.shape[1], atlas.shape[0]), 3, atlas.tobytes(), alignment=1)
        tex.build_mipmaps()
        tex.filter = (mgl.LINEAR_MIPMAP_LINEAR, mgl.LINEAR)
        tex.anisotropy = self.anisotropy
        tex.repeat_x = tex.repeat_y = False
        self._atlas = tex
        self._scene_prog = prog
        self._scene_buffers = [vbo, ibo]
        self.double_sided = mesh.double_sided

    def _release_scene(self) -> None:
        for obj in [self._scene_vao, self._atlas, *self._scene_buffers]:
            if obj is not None:
                obj.release()
        self._scene_vao, self._atlas, self._scene_buffers, self._scene_prog = None, None, [], None

    def release(self) -> None:
        self.activate()
        self._release_scene()
        for obj in (self.fbo, self._color, self._depth, *self._programs.values()):
            obj.release()
        self._programs = {}
        self.ctx.release()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    # --- drawing ---------------------------------------------------------------------------
    def mvp(self, T_world_cam: Array, camera: HeadCamera | None = None) -> bytes:
        """Column-major float32 clip-from-world matrix for ``T_world_cam`` (OpenCV camera)."""
        mvp = (camera or self.camera).gl_projection() @ gl_view(T_world_cam)
        return mvp.T.astype("f4").tobytes()

    def begin(self) -> None:
        """Bind the framebuffer, set the depth test and culling, clear."""
        mgl = self._mgl
        self.activate()
        self.fbo.use()
        self.ctx.enable(mgl.DEPTH_TEST)
        if self.double_sided:
            self.ctx.disable(mgl.CULL_FACE)
        else:
            self.ctx.enable(mgl.CULL_FACE)
        self.fbo.clear(*self.background, 1.0, depth=1.0)

    def draw_scene(self, mvp: bytes) -> None:
        if self._scene_vao is None or self._scene_prog is None or self._atlas is None:
            raise RuntimeError("Renderer.set_scene(...) must be called before rendering")
        self._scene_prog["u_mvp"].write(mvp)
        self._atlas.use(0)
        self._scene_vao.render()

    def read(self, n: int = 1, depth_tiles: Sequence[int] | None = None) -> tuple[Array, Array]:
        """Read the first n tiles back: (n, H, W, 3) uint8 RGB and (n, H, W) float32 z-buffer, top row first.
        ``depth_tiles``: only these tiles' z-buffers are read (one small read each), the others are NaN
        (None: all, in one read)."""
        self.activate()
        w, h, g = self.camera.width, self.camera.height, self._grid
        rows = int(np.ceil(n / g))
        cols = g if rows > 1 else n
        vp = (0, 0, w * cols, h * rows)
        rgb = np.frombuffer(self.fbo.read(viewport=vp, components=3, alignment=1), np.uint8)
        rgb = rgb.reshape(rows, h, cols, w, 3)[:, ::-1].transpose(0, 2, 1, 3, 4).reshape(rows * cols, h, w, 3)
        if depth_tiles is None:
            zb = np.frombuffer(
                self.fbo.read(viewport=vp, components=1, attachment=-1, dtype="f4", alignment=1), np.float32
            )
            zb = zb.reshape(rows, h, cols, w)[:, ::-1].transpose(0, 2, 1, 3).reshape(rows * cols, h, w)
            return rgb[:n], zb[:n]
        zb = np.full((n, h, w), np.nan, np.float32)
        for k in depth_tiles:
            tile = ((k % g) * w, (k // g) * h, w, h)
            raw = self.fbo.read(viewport=tile, components=1, attachment=-1, dtype="f4", alignment=1)
            zb[k] = np.frombuffer(raw, np.float32).reshape(h, w)[::-1]
        return rgb[:n], zb

    def render(self, T_world_cam: Float[Array, "4 4"]) -> tuple[Array, Array]:
        """One frame: (H, W, 3) uint8 RGB and (H, W) float32 depth in metres (0 = nothing)."""
        rgb, depth = self.render_many(np.asarray(T_world_cam)[None])
        return rgb[0], depth[0]

    def render_many(self, T_world_cam: Float[Array, "T 4 4"]) -> tuple[Array, Array]:
        """Frames for many camera poses: (T, H, W, 3) uint8 and (T, H, W) float32 depth."""
        rgbs, depths = [], []
        for rgb, depth in self.iter_render(T_world_cam):
            rgbs.append(rgb)
            depths.append(depth)
        if not rgbs:
            w, h = self.camera.width, self.camera.height
            return np.zeros((0, h, w, 3), np.uint8), np.zeros((0, h, w), np.float32)
        return np.concatenate(rgbs), np.concatenate(depths)

    def iter_render(self, T_world_cam: Float[Array, "T 4 4"], depth_every: int = 1):
        """Yield ``(rgb (n, H, W, 3), depth (n, H, W))`` batches of at most ``tiles`` frames, in order.
        ``depth_every``: depth only of every ``depth_every``-th frame (the last of each group, as motion
        blur's subframes need: one depth per frame), NaN for the others (fewer read-backs)."""
        T_world_cam = np.asarray(T_world_cam, dtype=np.float64)
        if depth_every < 1:
            raise ValueError(f"depth_every must be >= 1, got {depth_every}")
        w, h, g = self.camera.width, self.camera.height, self._grid
        for start in range(0, len(T_world_cam), self.tiles):
            poses = T_world_cam[start : start + self.tiles]
            self.begin()
            for k, T in enumerate(poses):
                self.fbo.viewport = ((k % g) * w, (k // g) * h, w, h)
                self.draw_scene(self.mvp(T))
            wanted = None
            if depth_every > 1:
                wanted = [k for k in range(len(poses)) if (start + k + 1) % depth_every == 0]
            rgb, zb = self.read(len(poses), wanted)
            yield rgb, self.camera.linear_depth(zb)

    def draw_mesh(
        self,
        positions: Float[Array, "V 3"],
        normals: Float[Array, "V 3"],
        faces: Array,
        color: tuple[float, float, float],
        mvp: bytes,
    ) -> None:
        """Draw a flat-coloured, shaded triangle mesh (overlays such as body capsules)."""
        self.activate()
        n = len(positions)
        data = np.concatenate(
            [positions, normals, np.zeros((n, 2)), np.tile([1.0, 1.0, 1.0, 0.0], (n, 1))], axis=1
        ).astype("f4")
        prog = self.program()
        vbo = self.ctx.buffer(data.tobytes())
        ibo = self.ctx.buffer(np.asarray(faces, dtype="i4").tobytes())
        vao = self.ctx.vertex_array(
            prog, [(vbo, "3f 3f 2f 4f", "in_pos", "in_normal", "in_uv", "in_color")], index_buffer=ibo
        )
        prog["u_mvp"].write(mvp)
        prog["u_flat"].value = (*color, 1.0)
        vao.render()
        prog["u_flat"].value = (0.0, 0.0, 0.0, 0.0)
        for obj in (vao, vbo, ibo):
            obj.release()
