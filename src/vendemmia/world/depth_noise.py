"""A D435-like depth noise model, applied to clean metric z-depth.

One module (≈ 570 lines) on purpose: the model's parameters and the compiled kernels that
apply them (classification of the pixels, perturbation, highlights) are read together, each
kernel being the model's formula written out step by step.

Intel's stereo error formula gives the RMS depth error of an active stereo camera:

    σ(z) = z² · s / (f · B)

with baseline ``B`` (0.05 m on the D435), subpixel disparity accuracy ``s`` (≈ 0.08) and the
depth imager's focal length ``f`` in pixels (≈ 424 px at 848 px width, HFOV ≈ 87–90°):
≈ 1 mm at 0.5 m, ≈ 4 mm at 1 m, ≈ 15 mm at 2 m.

Applied in this order, every random draw from the caller's ``numpy.random.Generator``:

1. out of range: z < ``min_range`` (0.2 m), z > ``max_range`` (3 m) or no return (0) → 0;
2. depth edges (a jump larger than ``edge_jump + edge_jump_rel · z`` to a 4-neighbour): the
   pixel is dropped with probability ``edge_drop``; of the edge pixels kept, a fraction
   ``flying_fraction`` become *flying pixels*, their depth drawn uniformly between the two
   sides of the jump;
3. thin structures: foreground narrower than ``thin_width_px`` pixels (horizontally or
   vertically, against a farther background), which stereo matching over its correlation
   window cannot resolve: dropped with probability ``thin_drop``, decided per
   ``thin_block_px`` square (holes, not salt-and-pepper), and of the rest a fraction
   ``thin_smear`` smeared, their depth drawn between the structure's and the background's.
   With ``imager_thin_width`` and the image's focal length (``apply(..., fx=...)``) the
   width counts pixels *of the depth imager* (``focal_px``), converted to the image's: a
   7 mm stem at 0.8 m is 3.7 imager pixels, under the 8 of :meth:`DepthNoiseModel.stereo`;
4. specular highlights (pixels given by the caller, e.g. near-white ones on waxy berries):
   dropped with probability ``specular_drop`` (the projector's pattern is lost in the glare);
5. Gaussian noise of standard deviation σ(z) on every remaining pixel, spatially correlated
   with ``correlated_share`` > 0: that share of its variance is a smooth field (unit
   Gaussians on a grid of ``correlation_px`` pixels, bilinearly interpolated and normalised
   back to unit variance), the rest independent per pixel, as a stereo depth map's error is
   correlated over its matching window;
6. random dropout of a fraction ``dropout`` of the pixels;
7. quantisation to ``depth_unit`` (the D435's 1 mm depth unit; 0 disables it).

Random numbers come from long fixed tables of Gaussian and uniform samples read from an offset
drawn from the caller's Generator (fast, and still deterministic given the Generator).
The defaults are the earlier model (steps 3 per pixel in image pixels, no smearing, no
highlights, independent noise): the classical perception's fitted constants were fitted on
it. :meth:`DepthNoiseModel.stereo` turns the rest on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba as nb
import numpy as np
from numpy.typing import NDArray

from vendemmia.errors import InputError
from vendemmia.validation import as_positive


@dataclass(frozen=True)
class DepthNoiseModel:
    """Parameters of the D435-like depth noise (see module docstring)."""

    baseline: float = 0.05
    subpixel: float = 0.08
    focal_px: float = 424.0
    min_range: float = 0.2
    max_range: float = 3.0
    edge_jump: float = 0.03
    edge_jump_rel: float = 0.03
    edge_drop: float = 0.5
    flying_fraction: float = 0.3
    thin_width_px: int = 3
    thin_drop: float = 0.7
    thin_smear: float = 0.0
    thin_block_px: int = 1
    imager_thin_width: bool = False
    specular_drop: float = 0.0
    correlated_share: float = 0.0
    correlation_px: int = 8
    dropout: float = 0.005
    depth_unit: float = 0.001

    def __post_init__(self) -> None:
        for name in ("baseline", "subpixel", "focal_px", "min_range", "max_range"):
            as_positive(name, getattr(self, name))
        if self.max_range <= self.min_range:
            raise InputError("max_range", "must be larger than min_range")
        for name in ("edge_drop", "flying_fraction", "thin_drop", "thin_smear",
                     "specular_drop", "correlated_share", "dropout"):
            value = float(getattr(self, name))
            if not 0.0 <= value <= 1.0:
                raise InputError(name, f"must be in [0, 1], got {value!r}")
        for name in ("edge_jump", "edge_jump_rel", "depth_unit"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0.0:
                raise InputError(name, f"must be finite and >= 0, got {value!r}")
        if int(self.thin_width_px) < 0:
            raise InputError("thin_width_px", "must be >= 0")
        for name in ("correlation_px", "thin_block_px"):
            if int(getattr(self, name)) < 1:
                raise InputError(name, "must be >= 1")
        if not isinstance(self.imager_thin_width, bool):
            raise InputError("imager_thin_width", "expected a bool")

    @classmethod
    def stereo(cls) -> DepthNoiseModel:
        """The model with stereo matching's losses on thin structures (module docstring,
        steps 3–5 in full): thin widths of 8 imager pixels, 85 % of thin pixels dropped in
        2×2 blocks and half of the rest smeared, highlights dropped at 80 %, 70 % of the
        noise's variance correlated over 8-pixel cells. The defaults keep the earlier model
        (3 image pixels, 70 % dropped per pixel, nothing smeared, independent noise)."""
        return cls(thin_width_px=8, thin_drop=0.85, thin_smear=0.5, thin_block_px=2,
                   imager_thin_width=True, specular_drop=0.8, correlated_share=0.7)

    def image_thin_width(self, fx: float | None) -> int:
        """``thin_width_px`` in the pixels of an image of focal length ``fx`` (px; None: the
        imager's own). Without ``imager_thin_width`` the width is in the image's pixels."""
        if fx is None or not self.imager_thin_width:
            return int(self.thin_width_px)
        value = float(fx)
        if not np.isfinite(value) or value <= 0.0:
            raise InputError("fx", f"must be finite and > 0, got {fx!r}")
        return math.ceil(self.thin_width_px * value / self.focal_px)

    def sigma(self, z: NDArray[np.floating] | float) -> NDArray[np.float64]:
        """RMS depth error (m) at z-depth ``z`` (m), without quantisation."""
        zz = np.asarray(z, dtype=np.float64)
        return zz * zz * (self.subpixel / (self.focal_px * self.baseline))

    def total_sigma(self, z: NDArray[np.floating] | float) -> NDArray[np.float64]:
        """RMS error including the quantisation to ``depth_unit`` (uniform, unit²/12)."""
        s = self.sigma(z)
        return np.sqrt(s * s + self.depth_unit**2 / 12.0)

    # ----------------------------------------------------------------------------------------

    def masks(
        self, depth: NDArray[np.floating], fx: float | None = None
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.float32]]:
        """Deterministic part of the model: (in_range, edge, thin, depth across the jump).

        ``edge``: a 4-neighbour differs by more than the jump threshold; ``thin``: within
        ``thin_width_px`` imager pixels (converted with ``fx``, see :meth:`image_thin_width`)
        on *both* sides (left and right, or up and down) the scene is farther by more than
        the threshold. Depths are metric z (m); the last array holds,
        on edge pixels, the depth (m, at most ``max_range``) on the other side of the jump.

        Raises:
            InputError: ``depth`` is not a 2-D image or holds NaN or an infinity.
        """
        z = _plain_image(depth)
        width = self.image_thin_width(fx)
        valid = np.empty(z.shape, dtype=np.bool_)
        edge = np.empty(z.shape, dtype=np.bool_)
        thin = np.empty(z.shape, dtype=np.bool_)
        other = np.empty(z.shape, dtype=np.float32)
        behind = np.empty(z.shape, dtype=np.float32)
        zf = np.empty(_padded_shape(z.shape, width), dtype=np.float32)
        if not _classify(z, *self._thresholds(width), zf, valid, edge, thin, other, behind):
            raise InputError("depth", "contains NaN or Inf")
        return valid, edge, thin, other

    def _thresholds(self, width: int) -> tuple[float, float, float, float, int]:
        return (self.min_range, self.max_range, self.edge_jump, self.edge_jump_rel, width)

    def apply(
        self, depth: NDArray[np.floating], rng: np.random.Generator, fx: float | None = None,
        specular: NDArray[np.bool_] | None = None,
    ) -> NDArray[np.float32]:
        """Noisy float32 depth (m) from clean metric z-depth ``depth`` (H, W), 0 = invalid.

        ``fx``: the image's focal length (px), to size thin structures in the imager's
        pixels (None: the image is the imager's); ``specular``: (H, W) bool, pixels of
        specular highlights (None: none).
        """
        z = _plain_image(depth)
        if not isinstance(rng, np.random.Generator):
            raise InputError("rng", "expected a numpy.random.Generator")
        h, w = z.shape
        if specular is None:
            shiny = _NO_SPECULAR
        else:
            shiny = np.ascontiguousarray(specular, dtype=np.bool_)
            if shiny.shape != z.shape:
                raise InputError("specular", f"expected shape {z.shape}, got {shiny.shape}")
        uniform, normal = _uniform_table(), _normal_table()
        if h * w > uniform.size:
            raise InputError("depth", f"at most {uniform.size} pixels, got {h * w}")
        start_u = int(rng.integers(0, uniform.size))
        start_g = int(rng.integers(0, normal.size))
        start_c = int(rng.integers(0, normal.size)) if self.correlated_share > 0.0 else 0
        width = self.image_thin_width(fx)
        ws = _Workspace.get(z.shape, width)
        if not _classify(z, *self._thresholds(width), ws.zf, ws.valid, ws.edge, ws.thin,
                         ws.other, ws.behind):
            raise InputError("depth", "contains NaN or Inf")
        out = np.empty_like(z)
        _perturb(
            z, ws.valid, ws.edge, ws.thin, ws.other, ws.behind, shiny, uniform, start_u,
            normal, start_g, start_c, self.edge_drop,
            (1.0 - self.edge_drop) * self.flying_fraction, self.thin_drop, self.thin_smear,
            self.specular_drop, math.sqrt(self.correlated_share),
            math.sqrt(1.0 - self.correlated_share), int(self.correlation_px),
            int(self.thin_block_px),
            self.subpixel / (self.focal_px * self.baseline), self.depth_unit,
            self.min_range, self.max_range, out,
        )
        n_drop = int(rng.binomial(h * w, self.dropout)) if self.dropout > 0.0 else 0
        if n_drop:
            out.ravel()[rng.integers(0, h * w, n_drop)] = 0.0
        return out

    def apply_rendered(self, depth: NDArray[np.floating], rgb: NDArray[np.uint8],
                       rng: np.random.Generator, fx: float) -> NDArray[np.float32]:
        """:meth:`apply` to a rendered frame: its colour image ``rgb`` (H, W, 3) gives the
        highlights (when ``specular_drop`` > 0), ``fx`` (px) its focal length."""
        shiny = highlights(rgb) if self.specular_drop > 0.0 else None
        return self.apply(depth, rng, fx=fx, specular=shiny)


def _plain_image(depth: NDArray[np.floating]) -> NDArray[np.float32]:
    """A 2-D, C-contiguous, writeable float32 image (the kind the compiled passes have one
    version for)."""
    z = np.ascontiguousarray(depth, dtype=np.float32)
    if z.ndim != 2:
        raise InputError("depth", f"expected a 2-D image, got shape {z.shape}")
    return z if z.flags.writeable else z.copy()


def _padded_shape(shape: tuple[int, ...], thin_width: int) -> tuple[int, int]:
    """Shape of :func:`_classify`'s scratch image: the depth image with a border of
    max(1, ``thin_width``) pixels all round."""
    pad = max(1, thin_width)
    return (shape[0] + 2 * pad, shape[1] + 2 * pad)


@nb.njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def _classify(
    z: NDArray[np.float32], min_range: float, max_range: float, edge_jump: float,
    edge_jump_rel: float, thin_width: int, zf: NDArray[np.float32], valid: NDArray[np.bool_],
    edge: NDArray[np.bool_], thin: NDArray[np.bool_], other: NDArray[np.float32],
    behind: NDArray[np.float32],
) -> bool:
    """The masks of :meth:`DepthNoiseModel.masks` into ``valid``, ``edge``, ``thin`` and
    ``other``, and into ``behind`` the background's depth behind a thin pixel (the nearer
    of its two farther sides, at most ``max_range``); ``zf`` is scratch of
    :func:`_padded_shape`: the depth with invalid pixels at
    2 ``max_range`` (very far), its borders replicated into the padding so that every
    neighbour is read at a fixed offset (the loops vectorise). Returns False if ``z`` holds a
    NaN or an infinity (the masks are then meaningless)."""
    h, w = z.shape
    pad = (zf.shape[0] - h) // 2
    lo_r = np.float32(min_range)
    hi_r = np.float32(max_range)
    far = np.float32(2.0 * max_range)
    jump = np.float32(edge_jump)
    grow = np.float32(1.0 + edge_jump_rel)
    shrink = np.float32(1.0 - edge_jump_rel)
    bad = 0
    for i in nb.prange(h):
        padded = zf[i + pad]
        z_row = z[i]
        valid_row = valid[i]
        for j in range(w):
            value = z_row[j]
            bad += not np.isfinite(value)
            inside = (value >= lo_r) & (value <= hi_r)
            valid_row[j] = inside
            padded[j + pad] = value if inside else far
        for j in range(pad):
            padded[j] = padded[pad]
            padded[w + pad + j] = padded[w + pad - 1]
    for i in range(pad):
        zf[i] = zf[pad]
        zf[h + pad + i] = zf[h + pad - 1]
    k = thin_width
    # The farthest within k pixels, sampled every ``stride`` pixels (a background seen
    # through a gap narrower than the stride may be missed: thin structures are wider).
    stride = max(1, k // 6)
    has_k = k > 0
    for i in nb.prange(h):
        r = i + pad
        row = zf[r, pad:pad + w]
        up = zf[r - 1, pad:pad + w]
        down = zf[r + 1, pad:pad + w]
        left = zf[r, pad - 1:pad - 1 + w]
        right = zf[r, pad + 1:pad + 1 + w]
        # The farthest within k pixels west, east, north and south, d outermost; every
        # maximum and minimum a select between two locals (the inner loops vectorise).
        west = row.copy()
        east = row.copy()
        north = row.copy()
        south = row.copy()
        for d in range(stride, k + stride, stride):
            d = min(d, k)
            west_d = zf[r, pad - d:pad - d + w]
            east_d = zf[r, pad + d:pad + d + w]
            north_d = zf[r - d, pad:pad + w]
            south_d = zf[r + d, pad:pad + w]
            for j in range(w):
                a = west_d[j]
                b = east_d[j]
                c = north_d[j]
                e = south_d[j]
                x = west[j]
                y = east[j]
                p = north[j]
                q = south[j]
                west[j] = a if a > x else x
                east[j] = b if b > y else y
                north[j] = c if c > p else p
                south[j] = e if e > q else q
        valid_row = valid[i]
        edge_row = edge[i]
        thin_row = thin[i]
        other_row = other[i]
        behind_row = behind[i]
        for j in range(w):
            centre = row[j]
            a = up[j]
            b = down[j]
            c = left[j]
            e = right[j]
            hi1 = a if a > b else b
            hi2 = c if c > e else e
            hi3 = hi1 if hi1 > hi2 else hi2
            largest = hi3 if hi3 > centre else centre
            lo1 = a if a < b else b
            lo2 = c if c < e else e
            lo3 = lo1 if lo1 < lo2 else lo2
            smallest = lo3 if lo3 < centre else centre
            above = centre * grow + jump  # farther than this: a jump away from the camera
            near_side = largest > above
            ok = valid_row[j]
            edge_row[j] = ok & (near_side | (smallest < centre * shrink - jump))
            across = largest if near_side else smallest
            other_row[j] = across if across < hi_r else hi_r
            we = west[j] if west[j] < east[j] else east[j]
            ns = north[j] if north[j] < south[j] else south[j]
            back = we if we > ns else ns
            thin_row[j] = ok & has_k & (back > above)
            behind_row[j] = back if back < hi_r else hi_r
    return bad == 0


@nb.njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def _perturb(
    z: NDArray[np.float32], valid: NDArray[np.bool_], edge: NDArray[np.bool_],
    thin: NDArray[np.bool_], other: NDArray[np.float32], behind: NDArray[np.float32],
    specular: NDArray[np.bool_], uniform: NDArray[np.float32], start_u: int,
    normal: NDArray[np.float32], start_g: int, start_c: int, edge_drop: float, p_fly: float,
    thin_drop: float, thin_smear: float, specular_drop: float, share_c: float,
    share_i: float, cell: int, block_px: int, k: float, depth_unit: float, min_range: float,
    max_range: float, out: NDArray[np.float32],
) -> None:
    """Steps 2–5 and 7 of the model (module docstring) per pixel: one uniform and one
    Gaussian sample each, a uniform per ``block_px`` square for the thin structures' holes
    (the pixel's own if 1) and the
    correlated field's Gaussians on a grid of ``cell`` pixels, read from the tables from the
    given offsets. ``specular`` is (H, W) or (1, 1) (none)."""
    h, w = z.shape
    gw = w // cell + 2  # grid nodes per row of the correlated field
    has_specular = specular.shape[0] == h and specular.shape[1] == w
    no_specular = np.zeros(w, dtype=np.bool_)
    drop_edge = np.float32(edge_drop)
    fly_until = np.float32(edge_drop + p_fly)
    fly_scale = np.float32(1.0 / p_fly) if p_fly > 0.0 else np.float32(0.0)
    drop_thin = np.float32(thin_drop)
    smear_until = np.float32(thin_drop + (1.0 - thin_drop) * thin_smear)
    smear_scale = (np.float32(1.0 / (smear_until - drop_thin)) if smear_until > drop_thin
                   else np.float32(0.0))
    drop_shiny = np.float32(specular_drop)
    gain = np.float32(k)
    unit = np.float32(depth_unit)
    inverse_unit = np.float32(1.0 / depth_unit) if depth_unit > 0.0 else np.float32(0.0)
    lo_r = np.float32(min_range)
    hi_r = np.float32(max_range)
    quantise = unit > 0.0
    inv_cell = 1.0 / cell
    # Per column: the correlated field's cell and interpolation weights; the holes' block.
    col_cell = np.empty(w, dtype=np.int64)
    col_weights = np.empty((3, w))  # the left node's weight, the right one's, their norm
    col_block = np.empty(w, dtype=np.int64)
    for j in range(w):
        gx = j * inv_cell
        c0 = int(gx)
        fx = gx - c0
        wx0 = 1.0 - fx
        col_cell[j] = c0
        col_weights[0, j] = wx0
        col_weights[1, j] = fx
        col_weights[2, j] = wx0 * wx0 + fx * fx
        col_block[j] = j // block_px
    blocks = w // block_px + 1
    for i in nb.prange(h):
        u_row = np.empty(w, dtype=np.float32)
        _table_row(uniform, start_u + i * w, u_row)
        ub_row = u_row
        if block_px > 1:
            block_values = np.empty(blocks, dtype=np.float32)
            _table_row(uniform, start_u + 7919 * (i // block_px) * blocks, block_values)
            ub_row = np.empty(w, dtype=np.float32)
            for j in range(w):
                ub_row[j] = block_values[col_block[j]]
        noise = np.empty(w, dtype=np.float32)
        _noise_row(normal, start_g + i * w, start_c, i, inv_cell, gw, share_c, share_i,
                   col_cell, col_weights, noise)
        shiny = specular[i] if has_specular else no_specular
        z_row = z[i]
        valid_row = valid[i]
        edge_row = edge[i]
        thin_row = thin[i]
        other_row = other[i]
        behind_row = behind[i]
        out_row = out[i]
        for j in range(w):  # branch-free, so that it vectorises
            u = u_row[j]
            ub = ub_row[j]
            value = z_row[j]
            on_edge = edge_row[j]
            on_thin = thin_row[j]
            dropped = ((on_edge & (u < drop_edge)) | (on_thin & (ub < drop_thin))
                       | (shiny[j] & (u < drop_shiny)))
            flying = on_edge & (u >= drop_edge) & (u < fly_until)  # between the jump's sides
            smeared = on_thin & (ub >= drop_thin) & (ub < smear_until)  # matched the background
            flown = value + (other_row[j] - value) * ((u - drop_edge) * fly_scale)
            smudged = value + (behind_row[j] - value) * ((ub - drop_thin) * smear_scale)
            value = flown if flying else (smudged if smeared else value)
            value += noise[j] * value * value * gain
            rounded = np.float32(np.rint(value * inverse_unit)) * unit
            value = rounded if quantise else value
            keep = valid_row[j] & (not dropped) & (lo_r <= value) & (value <= hi_r)
            out_row[j] = value if keep else np.float32(0.0)


@nb.njit(cache=True, nogil=True, inline="always")
def _noise_row(
    normal: NDArray[np.float32], start_g: int, start_c: int, i: int, inv_cell: float, gw: int,
    share_c: float, share_i: float, col_cell: NDArray[np.int64],
    col_weights: NDArray[np.float64], noise: NDArray[np.float32],
) -> None:
    """Row ``i`` of step 5's unit noise into ``noise``: ``share_i`` times the row's own
    Gaussians (from ``start_g``) plus, if ``share_c`` > 0, ``share_c`` times the correlated
    field, bilinear between the grid nodes of the rows above and below (``gw`` nodes a grid
    row, from ``start_c``) and normalised back to unit variance."""
    w = noise.shape[0]
    own = np.empty(w, dtype=np.float32)
    _table_row(normal, start_g, own)
    if share_c <= 0.0:
        for j in range(w):
            noise[j] = np.float32(share_i * own[j])
        return
    gy = i * inv_cell
    r0 = int(gy)
    fy = gy - r0
    wy0 = 1.0 - fy
    norm_y = wy0 * wy0 + fy * fy
    top = np.empty(gw + 1, dtype=np.float32)
    bottom = np.empty(gw + 1, dtype=np.float32)
    _table_row(normal, start_c + r0 * gw, top)
    _table_row(normal, start_c + (r0 + 1) * gw, bottom)
    for j in range(w):
        c0 = col_cell[j]
        wx0 = col_weights[0, j]
        fx = col_weights[1, j]
        field = (wy0 * (wx0 * top[c0] + fx * top[c0 + 1])
                 + fy * (wx0 * bottom[c0] + fx * bottom[c0 + 1]))
        field /= np.sqrt(norm_y * col_weights[2, j])
        noise[j] = np.float32(share_c * field + share_i * own[j])


@nb.njit(cache=True, nogil=True, inline="always")
def _table_row(table: NDArray[np.float32], start: int, out: NDArray[np.float32]) -> None:
    """``out[j] = table[(start + j) mod len(table)]`` (the length a power of two), as at
    most two contiguous copies."""
    size = table.shape[0]
    w = out.shape[0]
    s = start & (size - 1)
    first = min(w, size - s)
    out[:first] = table[s:s + first]
    if first < w:
        out[first:] = table[:w - first]


_NO_SPECULAR = np.zeros((1, 1), dtype=np.bool_)
HIGHLIGHT_LEVEL = 235  # of 255: a pixel whose every channel is this bright is a highlight


@nb.njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def _highlights(rgb: NDArray[np.uint8], level: int, out: NDArray[np.bool_]) -> None:
    h, w = out.shape
    lv = np.uint8(level)
    for i in nb.prange(h):
        for j in range(w):
            out[i, j] = (rgb[i, j, 0] >= lv) & (rgb[i, j, 1] >= lv) & (rgb[i, j, 2] >= lv)


def highlights(rgb: NDArray[np.uint8], level: int = HIGHLIGHT_LEVEL) -> NDArray[np.bool_]:
    """(H, W) pixels of an (H, W, 3) uint8 image bright in every channel (specular glare)."""
    img = np.ascontiguousarray(rgb, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError("rgb", f"expected (H, W, 3), got shape {img.shape}")
    out = np.empty(img.shape[:2], dtype=np.bool_)
    _highlights(img, int(level), out)
    return out


class _Workspace:
    """Reused buffers of the noise model, one set per image size and thin width, per process:
    ``zf`` the padded depth with invalid pixels very far, and the masks of :meth:`masks`. The
    model's results never alias them. Not for concurrent use from several threads."""

    _cache: ClassVar[dict[tuple[tuple[int, ...], int], _Workspace]] = {}

    def __init__(self, shape: tuple[int, ...], thin_width: int) -> None:
        self.zf = np.empty(_padded_shape(shape, thin_width), dtype=np.float32)
        self.other = np.empty(shape, dtype=np.float32)
        self.valid = np.empty(shape, dtype=bool)
        self.edge = np.empty(shape, dtype=bool)
        self.thin = np.empty(shape, dtype=bool)
        self.behind = np.empty(shape, dtype=np.float32)

    @classmethod
    def get(cls, shape: tuple[int, ...], thin_width: int) -> _Workspace:
        key = (shape, thin_width)
        ws = cls._cache.get(key)
        if ws is None:
            if len(cls._cache) >= 8:  # a few image sizes in practice
                cls._cache.clear()
            ws = cls._cache[key] = cls(shape, thin_width)
        return ws


_TABLE_SIZE = 1 << 22  # a power of two (the compiled passes wrap indices with a mask)
_TABLES: dict[str, NDArray[np.float32]] = {}


def _normal_table() -> NDArray[np.float32]:
    table = _TABLES.get("normal")
    if table is None:
        table = np.random.default_rng(0x0D435).standard_normal(_TABLE_SIZE, dtype=np.float32)
        table.flags.writeable = False
        _TABLES["normal"] = table
    return table


def _uniform_table() -> NDArray[np.float32]:
    table = _TABLES.get("uniform")
    if table is None:
        table = np.random.default_rng(0x0D436).random(_TABLE_SIZE, dtype=np.float32)
        table.flags.writeable = False
        _TABLES["uniform"] = table
    return table


def clean_range_gate(depth: NDArray[np.floating], model: DepthNoiseModel) -> NDArray[np.float32]:
    """Clean depth with only the range limits applied (no randomness)."""
    z = np.asarray(depth, dtype=np.float32).copy()
    z[(z < model.min_range) | (z > model.max_range)] = 0.0
    return z
