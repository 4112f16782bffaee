"""A D435-like depth noise model, applied to clean metric z-depth.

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
3. thin structures (foreground narrower than ``thin_width_px`` pixels, horizontally or
   vertically, against a farther background) are dropped with probability ``thin_drop``;
4. Gaussian noise of standard deviation σ(z) on every remaining pixel;
5. random dropout of a fraction ``dropout`` of the pixels;
6. quantisation to ``depth_unit`` (the D435's 1 mm depth unit; 0 disables it).

Random numbers come from long fixed tables of Gaussian and uniform samples read from an offset
drawn from the caller's Generator (fast, and still deterministic given the Generator).
A pixel's noise is independent of its neighbours (the real camera's error is partly
spatially correlated; ignoring that is conservative for averaging-based estimators).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import cv2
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
    dropout: float = 0.005
    depth_unit: float = 0.001

    def __post_init__(self) -> None:
        for name in ("baseline", "subpixel", "focal_px", "min_range", "max_range"):
            as_positive(name, getattr(self, name))
        if self.max_range <= self.min_range:
            raise InputError("max_range", "must be larger than min_range")
        for name in ("edge_drop", "flying_fraction", "thin_drop", "dropout"):
            value = float(getattr(self, name))
            if not 0.0 <= value <= 1.0:
                raise InputError(name, f"must be in [0, 1], got {value!r}")
        for name in ("edge_jump", "edge_jump_rel", "depth_unit"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0.0:
                raise InputError(name, f"must be finite and >= 0, got {value!r}")
        if int(self.thin_width_px) < 0:
            raise InputError("thin_width_px", "must be >= 0")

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
        self, depth: NDArray[np.floating]
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_], NDArray[np.float32]]:
        """Deterministic part of the model: (in_range, edge, thin, depth across the jump).

        ``edge``: a 4-neighbour differs by more than the jump threshold; ``thin``: within
        ``thin_width_px`` pixels on *both* sides (left and right, or up and down) the scene is
        farther by more than the threshold. Depths are metric z (m); the last array holds,
        on edge pixels, the depth (m, at most ``max_range``) on the other side of the jump.
        """
        z = np.asarray(depth, dtype=np.float32)
        ws = _Workspace.get(z.shape)
        self._analyse(z, ws)
        other = np.where(ws.near_side, ws.hi, ws.lo)
        np.minimum(other, np.float32(self.max_range), out=other)
        return ws.valid.copy(), ws.edge.copy(), ws.thin.copy(), other

    def _analyse(self, z: NDArray[np.float32], ws: _Workspace) -> None:
        """Fill ``ws`` with the masks of :meth:`masks` and the neighbourhood extremes.

        Written for speed (this runs on every noisy frame): float32 throughout, OpenCV
        morphology, and every intermediate in the reused buffers of ``ws`` (a fresh
        full-frame array costs more in page faults than the arithmetic on it).
        """
        valid, zf, z_above, tmp, tmp2 = ws.valid, ws.zf, ws.z_above, ws.tmp, ws.tmp2
        np.greater_equal(z, np.float32(self.min_range), out=valid)
        np.less_equal(z, np.float32(self.max_range), out=ws.bool_tmp)
        valid &= ws.bool_tmp
        np.copyto(zf, z)  # invalid pixels count as very far (2 max_range)
        np.logical_not(valid, out=ws.bool_tmp)
        np.copyto(zf, np.float32(self.max_range * 2.0), where=ws.bool_tmp)
        rel = np.float32(self.edge_jump_rel)
        jump = np.float32(self.edge_jump)
        np.multiply(zf, 1 + rel, out=z_above)  # farther than this: a jump away from the camera
        z_above += jump
        border = cv2.BORDER_REPLICATE
        cv2.dilate(zf, _CROSS, dst=ws.hi, borderType=border)
        cv2.erode(zf, _CROSS, dst=ws.lo, borderType=border)
        np.greater(ws.hi, z_above, out=ws.near_side)
        np.multiply(zf, 1 - rel, out=tmp)  # nearer than this: a jump toward the camera
        tmp -= jump
        np.less(ws.lo, tmp, out=ws.edge)
        ws.edge |= ws.near_side
        ws.edge &= valid
        k = int(self.thin_width_px)
        if k > 0:
            row = np.ones((1, k + 1), dtype=np.uint8)
            col = np.ones((k + 1, 1), dtype=np.uint8)
            # Max over [x-k, x] and over [x, x+k]; thin if both sides are farther.
            cv2.dilate(zf, row, dst=tmp, anchor=(k, 0), borderType=border)
            cv2.dilate(zf, row, dst=tmp2, anchor=(0, 0), borderType=border)
            np.minimum(tmp, tmp2, out=tmp)
            cv2.dilate(zf, col, dst=tmp2, anchor=(0, k), borderType=border)
            cv2.dilate(zf, col, dst=zf, anchor=(0, 0), borderType=border)  # zf: done with it
            np.minimum(tmp2, zf, out=tmp2)
            np.maximum(tmp, tmp2, out=tmp)
            np.greater(tmp, z_above, out=ws.thin)
            ws.thin &= valid
        else:
            ws.thin[...] = False

    def apply(
        self, depth: NDArray[np.floating], rng: np.random.Generator
    ) -> NDArray[np.float32]:
        """Noisy float32 depth (m) from clean metric z-depth ``depth`` (H, W), 0 = invalid."""
        z = np.asarray(depth, dtype=np.float32)
        if z.ndim != 2:
            raise InputError("depth", f"expected a 2-D image, got shape {z.shape}")
        if not np.isfinite(z).all():
            raise InputError("depth", "contains NaN or Inf")
        if not isinstance(rng, np.random.Generator):
            raise InputError("rng", "expected a numpy.random.Generator")
        ws = _Workspace.get(z.shape)
        self._analyse(z, ws)
        h, w = z.shape
        u = _draw(_uniform_table(), h * w, rng).reshape(h, w)
        gauss = _draw(_normal_table(), h * w, rng).reshape(h, w)

        out = z.copy()
        p_fly = (1.0 - self.edge_drop) * self.flying_fraction
        drop = np.less(u, np.float32(self.edge_drop), out=ws.drop)
        drop &= ws.edge
        mask = ws.bool_tmp
        if p_fly > 0.0:
            flying = np.less(u, np.float32(self.edge_drop + p_fly), out=mask)
            flying &= ws.edge
            flying &= ~drop
            fly = np.flatnonzero(flying)  # a few percent of the pixels at most
            zf = z.ravel().take(fly)
            other = np.where(ws.near_side.ravel().take(fly), ws.hi.ravel().take(fly),
                             ws.lo.ravel().take(fly))
            np.minimum(other, np.float32(self.max_range), out=other)
            t = (u.ravel().take(fly) - np.float32(self.edge_drop)) / np.float32(p_fly)
            out.ravel()[fly] = zf + (other - zf) * t
        np.less(u, np.float32(self.thin_drop), out=mask)
        mask &= ws.thin
        drop |= mask
        n_drop = int(rng.binomial(h * w, self.dropout)) if self.dropout > 0.0 else 0
        if n_drop:
            idx = rng.integers(0, h * w, n_drop)
            drop.ravel()[idx] = True
        # Gaussian error of standard deviation k z² (on the flying depth where it flies).
        k = np.float32(self.subpixel / (self.focal_px * self.baseline))
        noise = np.multiply(gauss, out, out=ws.tmp)
        noise *= out
        noise *= k
        out += noise
        if self.depth_unit > 0.0:
            np.multiply(out, np.float32(1.0 / self.depth_unit), out=out)
            np.rint(out, out=out)
            np.multiply(out, np.float32(self.depth_unit), out=out)
        keep = np.greater_equal(out, np.float32(self.min_range), out=mask)
        keep &= ws.valid
        np.less_equal(out, np.float32(self.max_range), out=ws.valid)  # valid: done with it
        keep &= ws.valid
        keep &= ~drop
        out *= keep
        return out


_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=np.uint8)


class _Workspace:
    """Reused per-shape buffers of the noise model (one set per image size, per process).

    The model's results never alias them: :meth:`DepthNoiseModel.apply` returns a fresh
    array and :meth:`DepthNoiseModel.masks` copies what it returns. Not for concurrent use
    from several threads.

    Float buffers hold depths in m: ``zf`` the depth with invalid pixels at 2 ``max_range``,
    ``z_above`` the threshold beyond which a neighbour is across a jump away from the camera,
    ``hi``/``lo`` the largest/smallest depth among the pixel and its 4-neighbours.
    """

    _cache: ClassVar[dict[tuple[int, ...], _Workspace]] = {}

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.zf = np.empty(shape, dtype=np.float32)
        self.z_above = np.empty(shape, dtype=np.float32)
        self.hi = np.empty(shape, dtype=np.float32)
        self.lo = np.empty(shape, dtype=np.float32)
        self.tmp = np.empty(shape, dtype=np.float32)
        self.tmp2 = np.empty(shape, dtype=np.float32)
        self.valid = np.empty(shape, dtype=bool)
        self.edge = np.empty(shape, dtype=bool)
        self.thin = np.empty(shape, dtype=bool)
        self.near_side = np.empty(shape, dtype=bool)
        self.drop = np.empty(shape, dtype=bool)
        self.bool_tmp = np.empty(shape, dtype=bool)

    @classmethod
    def get(cls, shape: tuple[int, ...]) -> _Workspace:
        ws = cls._cache.get(shape)
        if ws is None:
            if len(cls._cache) >= 8:  # a few image sizes in practice
                cls._cache.clear()
            ws = cls._cache[shape] = cls(shape)
        return ws


_TABLE_SIZE = 1 << 22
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


def _draw(table: NDArray[np.float32], n: int, rng: np.random.Generator) -> NDArray[np.float32]:
    """``n`` samples: a contiguous run of a fixed table from an offset drawn from ``rng``.

    Within a frame every pixel gets a distinct, independent sample; successive frames use
    different offsets. Drawing 300 000 fresh Gaussians costs ≈ 5 ms here, this ≈ 0.2 ms.
    """
    if n > table.size:
        return rng.standard_normal(n, dtype=np.float32)
    start = int(rng.integers(0, table.size))
    end = start + n
    if end <= table.size:
        return table[start:end]  # a read-only view: the callers never write into it
    return np.concatenate([table[start:], table[: end - table.size]])


def clean_range_gate(depth: NDArray[np.floating], model: DepthNoiseModel) -> NDArray[np.float32]:
    """Clean depth with only the range limits applied (no randomness)."""
    z = np.asarray(depth, dtype=np.float32).copy()
    z[(z < model.min_range) | (z > model.max_range)] = 0.0
    return z
