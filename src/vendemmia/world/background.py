"""The background of an RGB-D frame painted after rendering: the sky and the ground plane.

On the software rasteriser the two largest surfaces of the vineyard scene, MuJoCo's sky box
and its textured ground plane, cost several milliseconds of a 640×480 frame (2.5–6 ms
together, depending on the machine's load). Both are simple enough to draw exactly per pixel
once the scene has been rasterised without them: a pixel whose ray meets the ground plane
(within its extent, from above, before anything the rasteriser drew) shows the ground; a
pixel the rasteriser left empty and whose ray misses the ground shows the sky.

- **Sky**: the vertical gradient ``bottom + (top − bottom) · (0.5 + 0.45 sin e)``, e the
  elevation of the pixel's ray (MuJoCo's ``gradient`` sky box, fitted: within 1–2 of 255
  grey levels, 0.5 on average).
- **Ground**: a finite plane with a 2-D texture, lit as OpenGL's fixed pipeline lights it in
  MuJoCo, per pixel: texel · min(1, rgb · (Σ ambient + Σ diffuse · max(0, n · l)) +
  Σ specular · s · max(0, n · h)^(128 σ)), summed over the model's directional lights
  (their world directions at this frame) and the headlight (which shines along the
  camera's forward axis), with the material's rgb, specular s and shininess σ, and h the
  half-vector between the light and the direction to the camera (a local viewer); the
  cameras draw no shadows. MuJoCo lights the plane per vertex of a grid and filters the
  texture; here the nearest texel is taken and the light computed at every pixel. Its depth
  is the exact ray–plane intersection at the pixel's centre (with multisampling,
  ``offsamples > 0``, MuJoCo's depth comes from one sample off the centre, a fraction of a
  pixel away).

:func:`finish_rgbd_into` turns the raw OpenGL buffers into the frame: rows flipped to top-down,
the depth buffer converted to metric z-depth (0 where nothing is seen), and the background
painted.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from vendemmia.errors import ConfigurationError
from vendemmia.validation import FloatArray

# Where a textured material keeps its colour texture (mjtTextureRole.mjTEXROLE_RGB).
_RGB_ROLE = 1
# A geom's rgba when none is given: MuJoCo then colours it with its material's.
_DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)
# Rendered geometry counts as under the ground when the plane is nearer by this fraction
# (a margin over the depth buffer's rounding where a body touches the ground).
_UNDER_GROUND = 1e-4


@dataclass(frozen=True)
class SkyGradient:
    """The sky box's gradient as colour (0–255) = ``base + slope · sin e`` per channel."""

    base: FloatArray
    slope: FloatArray

    @classmethod
    def from_colors(cls, top: ArrayLike, bottom: ArrayLike) -> SkyGradient:
        """From the ``rgb1`` (top) and ``rgb2`` (bottom) colours in [0, 1] of the sky box."""
        t = 255.0 * np.clip(np.asarray(top, dtype=np.float64).reshape(3), 0.0, 1.0)
        b = 255.0 * np.clip(np.asarray(bottom, dtype=np.float64).reshape(3), 0.0, 1.0)
        return cls(base=0.5 * (t + b), slope=0.45 * (t - b))


@dataclass(frozen=True)
class PaintedGround:
    """A textured plane geom of a model (its lights are read at every frame, see
    :meth:`light`).

    Attributes:
        geom: the plane's geom id.
        material: its material id.
        origin: (3,) its centre in the world (m).
        axes: (3, 3) rows: its x axis, y axis and normal in the world.
        half_size: (2,) half extents along x and y (m).
        repeat: (2,) texture repetitions over the whole plane (``texrepeat``).
        texture: (H, W, 3) uint8 texels, row 0 at the texture's v = 1.
    """

    geom: int
    material: int
    origin: FloatArray
    axes: FloatArray
    half_size: FloatArray
    repeat: FloatArray
    texture: NDArray[np.uint8]

    @classmethod
    def from_model(cls, model: mujoco.MjModel, name: str) -> PaintedGround:
        """The plane geom ``name`` of ``model``, which must be a finite plane on the world
        body with a material and a 2-D texture (no emission, colour from the material), lit
        only by directional lights.

        Raises:
            ConfigurationError: naming what makes the plane impossible to paint.
        """
        geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if geom < 0:
            raise ConfigurationError(f"ground: no geom called {name!r}")
        if model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_PLANE:
            raise ConfigurationError(f"ground: geom {name!r} is not a plane")
        if model.geom_bodyid[geom] != 0:
            raise ConfigurationError(f"ground: plane {name!r} must be on the world body")
        half = np.array(model.geom_size[geom, :2], dtype=np.float64)
        if np.any(half <= 0.0):
            raise ConfigurationError(f"ground: plane {name!r} must be finite")
        material = int(model.geom_matid[geom])
        texture_id = int(model.mat_texid[material, _RGB_ROLE]) if material >= 0 else -1
        if texture_id < 0:
            raise ConfigurationError(f"ground: plane {name!r} needs a material with a texture")
        if model.tex_type[texture_id] != mujoco.mjtTexture.mjTEXTURE_2D:
            raise ConfigurationError(f"ground: plane {name!r}: its texture is not 2-D")
        if model.mat_texuniform[material]:
            raise ConfigurationError(f"ground: plane {name!r}: texuniform is not supported")
        if model.mat_emission[material] != 0.0:
            raise ConfigurationError(f"ground: plane {name!r}: emission is not supported")
        if not np.allclose(model.geom_rgba[geom], _DEFAULT_RGBA):
            # MuJoCo then colours the geom with its own rgba instead of the material's.
            raise ConfigurationError(f"ground: plane {name!r}: a geom rgba is not supported")
        h, w, c = (int(model.tex_height[texture_id]), int(model.tex_width[texture_id]),
                   int(model.tex_nchannel[texture_id]))
        start = int(model.tex_adr[texture_id])
        texels = np.asarray(model.tex_data[start:start + h * w * c]).reshape(h, w, c)
        if c < 3:
            raise ConfigurationError(f"ground: plane {name!r}: texture has {c} channels")
        _check_lights(model)
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, np.asarray(model.geom_quat[geom], dtype=np.float64))
        return cls(
            geom=int(geom),
            material=material,
            origin=np.array(model.geom_pos[geom], dtype=np.float64),
            axes=rotation.reshape(3, 3).T.copy(),
            half_size=half,
            repeat=np.array(model.mat_texrepeat[material], dtype=np.float64),
            texture=np.ascontiguousarray(texels[:, :, :3], dtype=np.uint8),
        )

    def light(self, model: mujoco.MjModel, data: mujoco.MjData, camera_forward: FloatArray
              ) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """The ground's lighting at this frame: the model's lights and headlight as they are
        set now, where ``data`` has them, for a camera looking along the unit world vector
        ``camera_forward`` (the headlight's direction). Returns (3,) the ambient and diffuse
        colour factor, rgb · (Σ ambient + Σ diffuse · n · l), unclamped; (S, 3) unit world
        directions towards the lights that can add a highlight (specular colour non-zero,
        above the plane: n · l > 0); (S, 3) their specular colours times the material's
        specular; and the specular exponent, 128 × the material's shininess.

        Raises:
            ConfigurationError: a light that is not directional has been turned on.
        """
        _check_lights(model)
        material = self.material
        normal = self.axes[2]
        albedo = np.asarray(model.mat_rgba[material, :3], dtype=np.float64)
        shine = float(model.mat_specular[material])
        total = np.zeros(3)
        towards: list[FloatArray] = []
        specular: list[FloatArray] = []
        sources = [(-np.asarray(data.light_xdir[k], dtype=np.float64), model.light_ambient[k],
                    model.light_diffuse[k], model.light_specular[k])
                   for k in range(model.nlight) if model.light_active[k]]
        head = model.vis.headlight
        if head.active:
            sources.append((-np.asarray(camera_forward, dtype=np.float64), head.ambient,
                            head.diffuse, head.specular))
        for to_light, ambient, diffuse, highlight in sources:
            facing = float(normal @ to_light)
            total += np.asarray(ambient, dtype=np.float64)
            total += np.asarray(diffuse, dtype=np.float64) * max(0.0, facing)
            colour = shine * np.asarray(highlight, dtype=np.float64)
            if facing > 0.0 and np.any(colour > 0.0):  # (OpenGL: none from behind)
                towards.append(to_light)
                specular.append(colour)
        return (albedo * total, np.array(towards, dtype=np.float64).reshape(-1, 3),
                np.array(specular, dtype=np.float64).reshape(-1, 3),
                128.0 * float(model.mat_shininess[material]))


def _check_lights(model: mujoco.MjModel) -> None:
    """Painting knows directional lights only (the cameras draw no shadows)."""
    for light in range(model.nlight):
        if model.light_active[light] and (
            model.light_type[light] != mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        ):
            raise ConfigurationError("ground: painting needs directional lights only")


@nb.njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def finish_rgbd_into(
    raw_rgb: NDArray[np.uint8], raw_depth: NDArray[np.float32], near: float, far: float,
    threshold: float, fx: float, fy: float, cx: float, cy: float,
    rotation: NDArray[np.float64], position: NDArray[np.float64], paint_sky: bool,
    sky_base: NDArray[np.float64], sky_slope: NDArray[np.float64], paint_ground: bool,
    ground_origin: NDArray[np.float64], ground_axes: NDArray[np.float64],
    ground_half: NDArray[np.float64], ground_repeat: NDArray[np.float64],
    texture: NDArray[np.uint8], ground_light: NDArray[np.float64],
    specular_towards: NDArray[np.float64], specular_colours: NDArray[np.float64],
    shininess: float, rgb: NDArray[np.uint8], depth: NDArray[np.float32],
) -> None:
    """The frame from OpenGL's bottom-up buffers (module docstring).

    ``raw_depth`` holds OpenGL depth values d ∈ [0, 1]; a value above ``threshold`` is
    background, anything else becomes the z-depth ``near·far / (far − d·(far − near))`` (m),
    in float32 like the buffer. ``rotation`` maps the optical frame (x right, y down, z
    forward) to the world and ``position`` is the camera's centre; ``fx, fy, cx, cy`` are the
    intrinsics (pixel centres at integer coordinates). A pixel whose ray meets the ground
    within its extent, from above, and nearer than what was rendered there (if anything)
    gets the ground's colour (``ground_light`` the ambient and diffuse factor; the specular
    lights' directions, colours and exponent, see :meth:`PaintedGround.light`) and depth;
    the other background pixels get the sky's colour if ``paint_sky`` (else they keep the
    rendered colour) and depth 0.
    """
    h, w = raw_depth.shape
    th, tw = texture.shape[0], texture.shape[1]
    nf = np.float32(near * far)
    span = np.float32(far - near)
    farf = np.float32(far)
    cut = np.float32(threshold)
    # Ray r = R · (u, v, 1) with u = (j − cx)/fx, v = (i − cy)/fy: r = R₀ u + b(v), b(v) =
    # R₁ v + R₂. Any linear function of r (its world z, its rate towards the plane n·r, the
    # plane's axes) is then a·u + c(v), with a per image and c per row. The plane is met at
    # z-depth t = height / (n·r), height = n·(o − p) < 0 (seen from above: face culling
    # hides its lower side), at in-plane coordinates (ex, ey)·(p − o) + t (ex, ey)·r.
    us = (np.arange(w) - cx) / fx
    normal = ground_axes[2]
    height = 0.0
    x0 = 0.0
    y0 = 0.0
    for k in range(3):
        height += normal[k] * (ground_origin[k] - position[k])
        x0 += ground_axes[0, k] * (position[k] - ground_origin[k])
        y0 += ground_axes[1, k] * (position[k] - ground_origin[k])
    rate_u = 0.0
    x_u = 0.0
    y_u = 0.0
    for k in range(3):
        rate_u += normal[k] * rotation[k, 0]
        x_u += ground_axes[0, k] * rotation[k, 0]
        y_u += ground_axes[1, k] * rotation[k, 0]
    # Texture coordinates: (0.5 ± 0.5 l / half) · repeat, as a + b·l.
    su = 0.5 * ground_repeat[0] / ground_half[0]
    sv = -0.5 * ground_repeat[1] / ground_half[1]
    tu0 = 0.5 * ground_repeat[0]
    tv0 = 0.5 * ground_repeat[1]
    # The ground's lit texels, flattened: (th · tw, 3).
    lit = np.empty((th * tw, 3), dtype=np.uint8)
    for a in range(th):
        for b in range(tw):
            for c in range(3):
                factor = min(1.0, ground_light[c])
                lit[a * tw + b, c] = np.uint8(min(255.0, texture[a, b, c] * factor + 0.5))
    shiny = specular_towards.shape[0]
    # Per specular light, the cosine below which its highlight, cosine^shininess times its
    # colour, adds less than 1e-3 of a grey level to any texel: it is not computed there.
    faint = np.zeros(shiny)
    for q in range(shiny):
        brightest = max(specular_colours[q, 0], specular_colours[q, 1],
                        specular_colours[q, 2]) * 255.0
        if brightest > 1e-3 and shininess > 0.0:
            faint[q] = (1e-3 / brightest) ** (1.0 / shininess)
    flat_texture = texture.reshape(th * tw, texture.shape[2])
    draw_ground = paint_ground and height < 0.0
    whole = 0.0 <= shininess <= 1024.0 and shininess == int(shininess)
    shallower = np.float32(1.0 - _UNDER_GROUND)  # nearer than this share of the depth
    flat_in = raw_rgb.reshape(h, 3 * w)
    flat_out = rgb.reshape(h, 3 * w)
    # Rows run in three passes that vectorise: depth (and which pixels are background),
    # then the ground and the sky for the whole row, branch-free, then the background's
    # pixels picked from those.
    for i in nb.prange(h):
        src = h - 1 - i
        depth_in = raw_depth[src]
        depth_out = depth[i]
        row_out = rgb[i]
        copy_in = flat_in[src]
        copy_out = flat_out[i]
        for j in range(3 * w):
            copy_out[j] = copy_in[j]
        background = 0
        for j in range(w):
            d = depth_in[j]
            far_away = d > cut
            background += far_away
            depth_out[j] = np.float32(0.0) if far_away else nf / (farf - d * span)
        if not draw_ground and (background == 0 or not paint_sky):
            continue  # (the ground can hide rendered geometry: below it)
        v = (i - cy) / fy
        b0 = rotation[0, 1] * v + rotation[0, 2]
        b1 = rotation[1, 1] * v + rotation[1, 2]
        b2 = rotation[2, 1] * v + rotation[2, 2]
        rate_v = normal[0] * b0 + normal[1] * b1 + normal[2] * b2
        x_v = ground_axes[0, 0] * b0 + ground_axes[0, 1] * b1 + ground_axes[0, 2] * b2
        y_v = ground_axes[1, 0] * b0 + ground_axes[1, 1] * b1 + ground_axes[1, 2] * b2
        texel = np.empty(w, dtype=np.int64)
        ground_z = np.empty(w, dtype=np.float32)
        sin_e = np.empty(w, dtype=np.float64)
        v2 = v * v + 1.0
        # The rate is linear in u: the row meets the ground (rate < 0) at one of its ends or
        # nowhere; and only background pixels need the sky.
        meets_ground = draw_ground and min(rate_u * us[0], rate_u * us[w - 1]) + rate_v < 0.0
        if meets_ground:
            for j in range(w):
                u = us[j]
                rate = rate_u * u + rate_v
                t = height / rate
                ground_z[j] = t
                texel[j] = -1
                # Only where the ground is in front and would show: nothing rendered there,
                # or something rendered behind it (buried).
                if not (rate < 0.0 and t >= near
                        and (depth_in[j] > cut or np.float32(t) < shallower * depth_out[j])):
                    continue
                lx = x0 + t * (x_u * u + x_v)
                ly = y0 + t * (y_u * u + y_v)
                if abs(lx) <= ground_half[0] and abs(ly) <= ground_half[1]:
                    tu = min(max(tu0 + su * lx, 0.0), 1e9)  # ≥ 0 on the plane
                    tv = min(max(tv0 + sv * ly, 0.0), 1e9)
                    col = min(int((tu - int(tu)) * tw), tw - 1)
                    row = min(int((tv - int(tv)) * th), th - 1)
                    texel[j] = row * tw + col
        else:
            texel[:] = -1
        # Specular with a local viewer, for every pixel of a row that meets the ground (a
        # pass that vectorises): the cosine n·h, h = (l + e)/‖l + e‖, e = −r/‖r‖ (to the eye).
        cosines = np.empty((shiny, w))
        if meets_ground:
            for q in range(shiny):
                l0 = specular_towards[q, 0]
                l1 = specular_towards[q, 1]
                l2 = specular_towards[q, 2]
                out_q = cosines[q]
                for j in range(w):
                    u = us[j]
                    r0 = rotation[0, 0] * u + b0
                    r1 = rotation[1, 0] * u + b1
                    r2 = rotation[2, 0] * u + b2
                    inverse = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
                    h0 = l0 + -r0 * inverse
                    h1 = l1 + -r1 * inverse
                    h2 = l2 + -r2 * inverse
                    out_q[j] = (normal[0] * h0 + normal[1] * h1 + normal[2] * h2) / np.sqrt(
                        h0 * h0 + h1 * h1 + h2 * h2)
        if background > 0 and paint_sky:
            for j in range(w):
                u = us[j]
                sin_e[j] = (rotation[2, 0] * u + b2) / np.sqrt(u * u + v2)
        for j in range(w):
            empty = depth_in[j] > cut
            k = texel[j]
            if k >= 0:  # (the ground shows here: decided in the texel pass)
                depth_out[j] = ground_z[j]
                if shiny == 0:
                    row_out[j, 0] = lit[k, 0]
                    row_out[j, 1] = lit[k, 1]
                    row_out[j, 2] = lit[k, 2]
                    continue
                s0 = ground_light[0]
                s1 = ground_light[1]
                s2 = ground_light[2]
                for q in range(shiny):
                    cosine = cosines[q, j]
                    if cosine > faint[q]:  # (below it the highlight adds < 1e-3 grey level)
                        power = _power(cosine, shininess, whole)
                        s0 += specular_colours[q, 0] * power
                        s1 += specular_colours[q, 1] * power
                        s2 += specular_colours[q, 2] * power
                row_out[j, 0] = np.uint8(min(255.0, flat_texture[k, 0] * min(1.0, s0) + 0.5))
                row_out[j, 1] = np.uint8(min(255.0, flat_texture[k, 1] * min(1.0, s1) + 0.5))
                row_out[j, 2] = np.uint8(min(255.0, flat_texture[k, 2] * min(1.0, s2) + 0.5))
            elif empty and paint_sky:
                for c in range(3):
                    value = sky_base[c] + sky_slope[c] * sin_e[j] + 0.5
                    row_out[j, c] = np.uint8(min(255.0, max(0.0, value)))


@nb.njit(cache=True, nogil=True, inline="always")
def _power(x: float, exponent: float, whole: bool) -> float:
    """``x ** exponent``; a whole ``exponent`` (``whole``) by repeated squaring, a few
    multiplications instead of ``pow`` (the same value to a few units in the last place)."""
    if not whole:
        return x**exponent
    n = int(exponent)
    result = 1.0
    while n:
        if n & 1:
            result *= x
        x *= x
        n >>= 1
    return result


@nb.njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def expose_into(rgb: NDArray[np.uint8], lut: NDArray[np.uint8]) -> None:
    """The camera's exposure, in place: each channel ``c`` of ``rgb`` (H, W, 3) through its
    table ``lut[c]`` (3, 256)."""
    h, w = rgb.shape[0], rgb.shape[1]
    for i in nb.prange(h):
        for j in range(w):
            for c in range(3):
                rgb[i, j, c] = lut[c, rgb[i, j, c]]


def exposure_table(gain: ArrayLike) -> NDArray[np.uint8]:
    """(3, 256) tables of a per-channel ``gain`` (3,) > 0, with a soft shoulder near white
    (values above 200 are compressed instead of clipped)."""
    g = np.asarray(gain, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(g)) or np.any(g <= 0.0):
        raise ConfigurationError(f"exposure: gains must be finite and > 0, got {g}")
    x = np.arange(256, dtype=np.float64)[None, :] * g[:, None]
    knee = 200.0
    over = np.maximum(x - knee, 0.0)
    y = np.where(x > knee, knee + (255.0 - knee) * (1.0 - np.exp(-over / (255.0 - knee))), x)
    return np.clip(y + 0.5, 0.0, 255.0).astype(np.uint8)
