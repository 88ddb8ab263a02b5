"""The simulated camera's fast renderer: the world's triangles rasterised by OpenGL
on the CPU (Mesa's llvmpipe through a headless EGL context, with moderngl).
One room: its shaders are strings whose uniforms and passes mean something only
beside the code that binds and runs them. It has the same materials, textures,
sun light, exposure model and lens as the ray caster in `sitl.raycast`, and
shadows from a shadow map instead of shadow rays.

Why a rasteriser: ray casting a 1080p frame costs about 2 s on two cores, most of
it the primary and shadow rays; llvmpipe's rasteriser draws the same 325 k
triangles in a fraction of that, so a survey's video renders as fast as it is
flown. One `Raster` per world and process (a GL context is per process).

Passes, per frame: (1) the sun's depth map, once per world (the field does not
move); (2) sky and scene into a linear-light float image, with the soil's clods
and furrows computed per fragment in world metres exactly as the ray caster does;
(3) the sensor: gain jitter, per-pixel exposure noise, the motion-blur streak and
radial distortion, then gamma, into 8-bit BGR read back in image order.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.camera_model import (
    OVERCAST_GAIN,
    SKY,
    Intrinsics,
    Look,
    Pose,
    albedo_of,
    camera_rotation,
)
from sitl.world import GRASS, SOIL, World

NEAR_M, FAR_M = 0.1, 600.0  # the grass plane reaches 150 m; depth is 24-bit
# The sun's depth map: texels per metre of the sunlit field. 4096 texels over a
# 20 m plot is 5 mm, finer than the narrowest seedling stalk (about 1 cm), so a
# stalk's shadow keeps its width.
SHADOW_TEXELS = 4096

# The wind: a plant's points sway along the gust, as far as they stand above its
# base (the stem base, the truth, stays put), each plant in its own phase.
_SWAY = """
uniform vec2 gust;       // ENU metres a point 1 m above its base moves
uniform float gust_t;    // the frame's instant, seconds
vec3 swayed(vec3 p, float sway_m, float phase) {
    // a maize plant's own sway is about half a second to a second a cycle
    return p + vec3(gust * sway_m * sin(phase + 6.283185307 * 0.8 * gust_t), 0.0);
}
"""

_SCENE_VS = (
    _SWAY
    + """
uniform mat4 view_proj;
in vec3 in_pos;
in float in_tint;
in float in_kind;
in float in_sway;
in float in_phase;
out vec3 v_pos;
out float v_tint;
flat out int v_kind;
void main() {
    v_pos = swayed(in_pos, in_sway, in_phase);
    v_tint = in_tint;
    v_kind = int(in_kind + 0.5);
    gl_Position = view_proj * vec4(v_pos, 1.0);
}
"""
)

# The value noise of sitl.raycast._texture, hashed on integer cells with an integer
# hash (GLSL's sin() loses the precision a float hash needs at these magnitudes).
_NOISE = """
float cell_hash(int ix, int iy, uint seed) {
    uint h = uint(ix) * 0x8da6b343u ^ uint(iy) * 0xd8163841u ^ seed * 0xcb1ab31fu;
    h ^= h >> 16; h *= 0x7feb352du; h ^= h >> 15; h *= 0x846ca68bu; h ^= h >> 16;
    return float(h & 0x00ffffffu) / 16777216.0;
}
float value_noise(vec2 p, float cell, uint seed) {
    vec2 g = p / cell;
    vec2 i = floor(g);
    vec2 f = g - i;
    vec2 s = f * f * (3.0 - 2.0 * f);
    int ix = int(i.x), iy = int(i.y);
    float top = mix(cell_hash(ix, iy, seed), cell_hash(ix + 1, iy, seed), s.x);
    float bot = mix(cell_hash(ix, iy + 1, seed), cell_hash(ix + 1, iy + 1, seed), s.x);
    return mix(top, bot, s.y);
}
"""

# The sensor: exposure gain, per-pixel noise, gamma, BGR out. Compiled per
# variant: llvmpipe runs both sides of a branch, so what a frame does not need is
# left out of its shader rather than skipped at run time.
_EXPOSE = """
uniform float gain;
uniform float noise_sd;
uniform uint frame_seed;
uvec3 pcg3d(uvec3 v) {  // Jarzynski and Olano's hash: three 32-bit values
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z; v.y += v.z * v.x; v.z += v.x * v.y;
    return v;
}
vec3 gaussian3(ivec2 px) {  // N(0, 1) per channel, Box-Muller on hashed uniforms
    uvec3 h1 = pcg3d(uvec3(uint(px.x), uint(px.y), frame_seed));
    uvec3 h2 = pcg3d(h1 ^ 0x9e3779b9u);
    vec3 u1 = (vec3(h1 >> 8u) + 0.5) / 16777216.0;
    vec3 u2 = vec3(h2 >> 8u) / 16777216.0;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307 * u2);
}
vec3 exposed(vec3 c, ivec2 px) {  // the linear light a pixel reads out
    c *= gain;
#ifdef NOISE
    c += noise_sd * gaussian3(px);
#endif
    return c;
}
vec4 to_frame(vec3 c) { return vec4(pow(clamp(c, 0.0, 1.0), vec3(1.0 / 2.2)).bgr, 1.0); }
"""

# Pass 1, the geometry: per pixel the facing side's normal (octahedral, two bytes),
# the material and the part's tint; the depth buffer gives the position back.
_GBUFFER_FS = """
uniform vec3 eye;
in vec3 v_pos;
in float v_tint;
flat in int v_kind;
out vec4 g;
vec2 octahedral(vec3 n) {
    n /= abs(n.x) + abs(n.y) + abs(n.z);
    vec2 o = n.z >= 0.0 ? n.xy : (1.0 - abs(n.yx)) * sign(n.xy);
    return o * 0.5 + 0.5;
}
void main() {
    vec3 n = normalize(cross(dFdx(v_pos), dFdy(v_pos)));
    n *= dot(n, eye - v_pos) < 0.0 ? -1.0 : 1.0;  // two-sided leaves
    g = vec4(octahedral(n), (float(v_kind) + 0.5) / 8.0, clamp(0.5 * v_tint, 0.0, 1.0));
}
"""

# Pass 2, the light, once per pixel (llvmpipe does not skip occluded work well):
# sky, or sun and shade on the material with the soil's clods and furrows.
_SHADE_FS = (
    _NOISE
    + _EXPOSE
    + f"""
#define OVERCAST_GAIN {OVERCAST_GAIN}
uniform sampler2D g_buffer;
uniform sampler2D g_depth;
uniform mat3 cam_to_enu;
uniform vec3 eye;
uniform vec4 pinhole;  // fx, fy, cx, cy of the image drawn
uniform vec3 sun;
uniform vec3 albedo[6];
uniform vec3 sky;
uniform vec2 across_rows;   // ENU unit vector across the rows
uniform float row_spacing;
#ifdef SHADOWS
uniform mat4 sun_proj;
uniform sampler2DShadow sun_depth;
#endif
out vec4 color;
vec3 from_octahedral(vec2 e) {{
    e = e * 2.0 - 1.0;
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    if (n.z < 0.0) n.xy = (1.0 - abs(n.yx)) * sign(n.xy);
    return normalize(n);
}}
void main() {{
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 g = texelFetch(g_buffer, px, 0);
    float depth = texelFetch(g_depth, px, 0).r;
    vec3 ray = cam_to_enu * vec3((vec2(px) + 0.5 - pinhole.zw) / pinhole.xy, 1.0);
    float zc = 2.0 * {NEAR_M} * {FAR_M}
        / ({FAR_M} + {NEAR_M} - (2.0 * depth - 1.0) * ({FAR_M} - {NEAR_M}));
    vec3 p = eye + ray * zc;  // the surface point, ENU metres
    vec3 n = from_octahedral(g.xy);
    int kind = int(g.z * 8.0);
    float lam = clamp(dot(n, sun), 0.0, 1.0);
#ifdef OVERCAST
    lam = OVERCAST_GAIN * (0.5 + 0.5 * n.z);  // the sky dome (sitl.raycast)
#endif
#ifdef SHADOWS
    vec4 s = sun_proj * vec4(p + n * 0.003, 1.0);
    vec3 c = s.xyz / s.w * 0.5 + 0.5;
    // a receiver beyond the farthest caster (the grass plane) is compared at the
    // far end: shaded wherever anything stands between it and the sun
    c.z = min(c.z, 1.0);
    if (all(greaterThan(c.xy, vec2(0.0))) && all(lessThan(c.xy, vec2(1.0))))
        lam *= texture(sun_depth, c);
#endif
    float nz = 0.5 * value_noise(p.xy, 0.015, 1u) + 0.3 * value_noise(p.xy, 0.06, 2u)
             + 0.2 * value_noise(p.xy, 0.3, 3u);
    float b = 2.0 * g.w;
    if (kind == {SOIL})
        b = 0.65 + 0.6 * nz + 0.12 * cos(6.283185307 * dot(p.xy, across_rows) / row_spacing);
    if (kind == {GRASS}) b = 0.7 + 0.6 * nz;
    vec3 lit = albedo[kind] * b * (0.38 + 0.9 * lam);
    if (depth == 1.0) lit = sky * (0.85 + 0.15 * clamp(normalize(ray).z, 0.0, 1.0));
#ifdef FUSED
    color = to_frame(exposed(lit, px));
#else
    color = vec4(lit, 1.0);
#endif
}}
"""
)

_DEPTH_VS = (
    _SWAY
    + """
uniform mat4 view_proj;
in vec3 in_pos;
in float in_sway;
in float in_phase;
void main() { gl_Position = view_proj * vec4(swayed(in_pos, in_sway, in_phase), 1.0); }
"""
)

_QUAD_VS = """
in vec2 in_xy;
void main() { gl_Position = vec4(in_xy, 0.0, 1.0); }
"""

# The second pass, where a frame needs one: the motion-blur streak and the lens's
# radial distortion resample the linear image before read-out.
_SENSOR_FS = (
    _EXPOSE
    + """
uniform sampler2D linear_img;
uniform vec4 out_pinhole;   // fx, fy, cx, cy of the output frame
uniform vec4 lin_pinhole;   // of the (larger, undistorted) linear image
uniform vec2 lin_size;
uniform ivec2 out_size;
uniform float k1;
out vec4 color;
vec3 pixel(ivec2 px) {
    px = clamp(px, ivec2(0), out_size - 1);
#ifdef DISTORT
    vec2 d = (vec2(px) + 0.5 - out_pinhole.zw) / out_pinhole.xy;  // distorted
    vec2 x = d;
    for (int i = 0; i < 4; i++) x = d / (1.0 + k1 * dot(x, x));
    vec3 c = texture(linear_img, (x * lin_pinhole.xy + lin_pinhole.zw) / lin_size).rgb;
#else
    vec3 c = texelFetch(linear_img, px, 0).rgb;
#endif
    return exposed(c, px);
}
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec3 c = vec3(0.0);
    for (int j = 0; j < BLUR_TAPS; j++) c += pixel(px + ivec2(j - BLUR_TAPS / 2, 0));
    color = to_frame(c / float(BLUR_TAPS));
}
"""
)


def _source(body: str, **defines) -> str:
    head = "#version 330\n" + "".join(
        f"#define {k} {int(v)}\n" for k, v in defines.items() if v is not False
    )
    return head + body


def _projection(fx, fy, cx, cy, w, h) -> np.ndarray:
    """OpenCV camera frame (x right, y down, z forward) to clip space, with image
    row 0 at the bottom of the framebuffer, so a read-back comes out top row first."""
    a = (FAR_M + NEAR_M) / (FAR_M - NEAR_M)
    b = -2 * FAR_M * NEAR_M / (FAR_M - NEAR_M)
    return np.array(
        [
            [2 * fx / w, 0, 2 * cx / w - 1, 0],
            [0, 2 * fy / h, 2 * cy / h - 1, 0],
            [0, 0, a, b],
            [0, 0, 1, 0],
        ]
    )


def _view(R: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """ENU to the camera frame whose axes are R's columns."""
    v = np.eye(4)
    v[:3, :3] = R.T
    v[:3, 3] = -R.T @ eye
    return v


def _gl(m: np.ndarray) -> bytes:
    """A matrix as GLSL wants it: column-major float32."""
    return np.asarray(m, np.float32).T.tobytes()


def sun_vector(look: Look) -> np.ndarray:
    a, e = math.radians(look.sun_azimuth_deg), math.radians(look.sun_elevation_deg)
    return np.array([math.sin(a) * math.cos(e), math.cos(a) * math.cos(e), math.sin(e)])


def _undistorted_extent(intr: Intrinsics) -> tuple[float, float]:
    """The largest |x|, |y| (normalised, undistorted) that an output pixel sees."""
    u = np.array([0.0, intr.width_px, 0.0, intr.width_px, intr.cx, 0.0])
    v = np.array([0.0, 0.0, intr.height_px, intr.height_px, 0.0, intr.cy])
    xd, yd = (u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy
    x, y = xd, yd
    for _ in range(4 if intr.k1 else 0):
        f = 1 + intr.k1 * (x * x + y * y)
        x, y = xd / f, yd / f
    return float(np.abs(x).max()), float(np.abs(y).max())


class Raster:
    """The world uploaded once into a GL context; `render` draws a frame."""

    def __init__(self, world: World):
        self.ctx = ctx = gl_context()
        self.world = world
        pos, tint, kind, sway, phase, idx, casters, k = [], [], [], [], [], [], [], 0
        for m in world.meshes:
            if not len(m.triangles):
                continue
            v = m.vertices_enu_m.astype(np.float32)
            t = np.zeros(len(v), np.float32)  # a part's tint is the same on all
            t[m.triangles.ravel()] = np.repeat(m.tint, 3)  # its triangles
            pos.append(v)
            tint.append(t)
            kind.append(np.full(len(v), m.kind, np.float32))
            zero = np.zeros(len(v), np.float32)
            sway.append(zero if m.sway_m is None else m.sway_m)
            phase.append(zero if m.phase is None else m.phase)
            idx.append(m.triangles.astype(np.uint32) + k)
            if m.kind != GRASS:  # the grass plane only receives shadows
                casters.append(v)
            k += len(v)
        verts = np.column_stack(
            [np.vstack(pos), *(np.concatenate(c) for c in (tint, kind, sway, phase))]
        ).astype(np.float32)
        d = world.day
        a = np.random.default_rng(world.seed + 3).uniform(0, 2 * np.pi)  # the wind's
        self._gust = (float(d.wind_m * np.cos(a)), float(d.wind_m * np.sin(a)))
        self.n_triangles = sum(len(i) for i in idx)
        self._vbo = ctx.buffer(verts.tobytes())
        self._ibo = ctx.buffer(np.vstack(idx).astype(np.uint32).tobytes())
        self._casters = np.vstack(casters)
        depth = ctx.program(
            vertex_shader=_source(_DEPTH_VS),
            fragment_shader=_source("void main() {}\n"),
        )
        self._depth = (
            depth,
            ctx.vertex_array(
                depth,
                [(self._vbo, "3f 8x 1f 1f", "in_pos", "in_sway", "in_phase")],
                self._ibo,
            ),
        )
        self._quad = ctx.buffer(np.array([-1, -1, 3, -1, -1, 3], np.float32).tobytes())
        self._programs: dict = {}
        self._sun_key = None
        self._targets: dict = {}

    def _program(self, key, vs: str, fs: str, buffers, index=None, **defines):
        """A compiled variant and its vertex array, and whether it is new."""
        if key in self._programs:
            return (*self._programs[key], False)
        prog = self.ctx.program(
            vertex_shader=_source(vs), fragment_shader=_source(fs, **defines)
        )
        vao = self.ctx.vertex_array(prog, buffers, *([index] if index else []))
        self._programs[key] = (prog, vao)
        return prog, vao, True

    def _gbuffer(self):
        prog, vao, _ = self._program(
            "gbuffer",
            _SCENE_VS,
            _GBUFFER_FS,
            [
                (
                    self._vbo,
                    "3f 1f 1f 1f 1f",
                    "in_pos",
                    "in_tint",
                    "in_kind",
                    "in_sway",
                    "in_phase",
                )
            ],
            self._ibo,
        )
        return prog, vao

    def _shade(self, shadows: bool, fused: bool, noise: bool, overcast: bool):
        shadows = shadows and not overcast
        prog, vao, new = self._program(
            ("shade", shadows, fused, noise, overcast),
            _QUAD_VS,
            _SHADE_FS,
            [(self._quad, "2f", "in_xy")],
            SHADOWS=shadows,
            OVERCAST=overcast,
            FUSED=fused,
            NOISE=noise,
        )
        if new:
            prog["albedo"].write(
                np.array(
                    [albedo_of(self.world)[i] for i in range(6)], np.float32
                ).tobytes()
            )
            prog["sky"].value = tuple(float(c) for c in SKY)
            u = self.world.to_enu(np.array([[0.0, 1.0, 0.0]]))[0, :2]
            prog["across_rows"].value = (float(u[0]), float(u[1]))
            prog["row_spacing"].value = float(self.world.field.spec.row_spacing_m)
            prog["g_buffer"].value, prog["g_depth"].value = 0, 1
            if shadows:
                prog["sun_depth"].value = 2
        return prog, vao

    def _sensor(self, noise: bool, distort: bool, taps: int):
        prog, vao, new = self._program(
            ("sensor", noise, distort, taps),
            _QUAD_VS,
            _SENSOR_FS,
            [(self._quad, "2f", "in_xy")],
            NOISE=noise,
            DISTORT=distort,
            BLUR_TAPS=taps,
        )
        if new:
            prog["linear_img"].value = 0
        return prog, vao

    def _sun_map(self, look: Look, time_s: float):
        """The sun's depth map of the field (one per sun direction, and per frame
        where the wind moves the plants)."""
        key = (look.sun_azimuth_deg, look.sun_elevation_deg)
        if any(self._gust):
            key += (time_s,)
        if self._sun_key == key:
            return
        ctx, sun = self.ctx, sun_vector(look)
        up = np.array([0.0, 0.0, 1.0]) if abs(sun[2]) < 0.99 else np.array([0, 1.0, 0])
        x = np.cross(up, -sun)
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(-sun, x), -sun])  # looking along the light
        centre = self._casters.mean(axis=0)
        local = (self._casters - centre) @ R
        pad = 0.05 + 3.0 * math.hypot(*self._gust)  # a 3 m plant's sway, and some
        lo, hi = local.min(axis=0) - pad, local.max(axis=0) + pad
        ortho = np.diag([*(2 / (hi - lo)), 1.0])
        ortho[:3, 3] = -(hi + lo) / (hi - lo)
        self._sun_proj = ortho @ _view(R, centre)
        if not hasattr(self, "_sun_tex"):
            self._sun_tex = ctx.depth_texture((SHADOW_TEXELS, SHADOW_TEXELS))
            self._sun_tex.compare_func = "<="
            self._sun_tex.repeat_x = self._sun_tex.repeat_y = False
            self._sun_fbo = ctx.framebuffer(depth_attachment=self._sun_tex)
        self._sun_fbo.use()
        self._sun_fbo.clear(depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.polygon_offset = (2.0, 4.0)  # slope-scaled bias against shadow acne
        prog, vao = self._depth
        prog["view_proj"].write(_gl(self._sun_proj))
        self._wind(prog, time_s)
        vao.render()
        ctx.polygon_offset = (0.0, 0.0)
        self._sun_key = key

    def _target(self, intr: Intrinsics):
        """The images a frame is drawn through: the G-buffer and linear image at
        the pinhole that covers every output pixel's ray (larger under
        distortion), and the 8-bit frame."""
        key = (intr.width_px, intr.height_px, intr.k1)
        if key not in self._targets:
            ctx, size = self.ctx, (intr.width_px, intr.height_px)
            lw, lh = size
            pin = (intr.fx, intr.fy, intr.cx, intr.cy)
            if intr.k1:
                ex, ey = _undistorted_extent(intr)
                lw = max(lw, int(math.ceil(2 * ex * intr.fx)) + 2)
                lh = max(lh, int(math.ceil(2 * ey * intr.fy)) + 2)
                pin = (intr.fx, intr.fy, lw / 2, lh / 2)
            g, depth = ctx.texture((lw, lh), 4), ctx.depth_texture((lw, lh))
            for t in (g, depth):
                t.filter = (ctx.NEAREST, ctx.NEAREST)
            lin = ctx.texture((lw, lh), 4, dtype="f4")
            lin.filter = (ctx.LINEAR, ctx.LINEAR)
            lin.repeat_x = lin.repeat_y = False
            self._targets[key] = {
                "g": g,
                "depth": depth,
                "g_fbo": ctx.framebuffer([g], depth),
                "lin": lin,
                "lin_fbo": ctx.framebuffer([lin]),
                "out": ctx.framebuffer([ctx.renderbuffer(size, 4)]),
                "pinhole": pin,
                "size": (lw, lh),
            }
        return self._targets[key]

    def render(
        self,
        intr: Intrinsics,
        pose: Pose,
        look: Look | None = None,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """The frame as 8-bit BGR, H x W x 3 (as `sitl.camera.render`)."""
        ctx = self.ctx
        look = look or Look()
        rng = rng or np.random.default_rng(0)
        gain = 1 + rng.normal(0, look.gain_jitter)
        frame_seed = int(rng.integers(0, 2**32))
        noise = look.noise_sd > 0
        shadows = look.shadows and not look.overcast  # no sun, no cast shadows
        if shadows:
            self._sun_map(look, pose.time_s)
        # the streak a turning camera smears during the exposure (as sitl.raycast)
        taps = int(
            round(abs(math.radians(pose.yaw_rate_dps)) * look.exposure_s * intr.fx)
        )
        taps = taps if taps >= 2 else 1
        fused = taps == 1 and not intr.k1  # read out as it is shaded: no third pass
        t = self._target(intr)
        pin, (lw, lh) = t["pinhole"], t["size"]
        R = camera_rotation(pose.yaw_deg, pose.pitch_deg, pose.roll_deg)
        eye = np.asarray(pose.position_enu_m, float)
        t["g_fbo"].use()
        t["g_fbo"].clear(depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        prog, vao = self._gbuffer()
        prog["view_proj"].write(_gl(_projection(*pin, lw, lh) @ _view(R, eye)))
        self._wind(prog, pose.time_s)
        prog["eye"].value = tuple(float(c) for c in eye)
        vao.render()
        ctx.disable(ctx.DEPTH_TEST)
        (t["out"] if fused else t["lin_fbo"]).use()
        prog, vao = self._shade(shadows, fused, noise, look.overcast)
        prog["cam_to_enu"].write(_gl(R))
        prog["eye"].value = tuple(float(c) for c in eye)
        prog["pinhole"].value = pin
        if "sun" in prog:  # not under cloud
            prog["sun"].value = tuple(float(c) for c in sun_vector(look))
        t["g"].use(0)
        t["depth"].use(1)
        if shadows:
            prog["sun_proj"].write(_gl(self._sun_proj))
            self._sun_tex.use(2)
        self._expose(prog, gain, look.noise_sd, frame_seed)
        vao.render()
        if not fused:
            prog, vao = self._sensor(noise, bool(intr.k1), taps)
            t["out"].use()
            t["lin"].use(0)
            prog["out_size"].value = (intr.width_px, intr.height_px)
            self._expose(prog, gain, look.noise_sd, frame_seed)
            if intr.k1:
                prog["out_pinhole"].value = (intr.fx, intr.fy, intr.cx, intr.cy)
                prog["lin_pinhole"].value = pin
                prog["lin_size"].value = (lw, lh)
                prog["k1"].value = float(intr.k1)
            vao.render()
        data = t["out"].read(components=3, alignment=1)
        frame = np.frombuffer(
            bytearray(data), np.uint8
        )  # writable, as the ray caster's
        return frame.reshape(intr.height_px, intr.width_px, 3)

    def _wind(self, prog, time_s: float) -> None:
        prog["gust"].value = self._gust
        prog["gust_t"].value = float(time_s)

    @staticmethod
    def _expose(prog, gain: float, noise_sd: float, frame_seed: int) -> None:
        """The read-out's uniforms, where the program reads out."""
        if "gain" in prog:
            prog["gain"].value = float(gain)
        if "noise_sd" in prog:
            prog["noise_sd"].value = float(noise_sd)
            prog["frame_seed"].value = frame_seed


def gl_context():
    """A headless OpenGL context: EGL (Mesa's llvmpipe where there is no GPU), else
    the platform's default (GLX, WGL, CGL)."""
    import moderngl

    try:
        return moderngl.create_standalone_context(backend="egl")
    except Exception:
        return moderngl.create_standalone_context()


def check_available() -> None:
    """Raise `RendererUnavailable`, saying what to install, where no OpenGL
    context can be made here (a cheap probe before a worker depends on it)."""
    from sitl.camera_model import RendererUnavailable

    try:
        gl_context().release()
    except Exception as e:
        raise RendererUnavailable(
            f"the simulated camera's rasteriser needs OpenGL ({e}); on Debian "
            "install libegl1 libegl-mesa0 libgl1-mesa-dri, or choose the ray "
            "caster (--renderer raycast), about 10 times slower at 1080p"
        ) from e
