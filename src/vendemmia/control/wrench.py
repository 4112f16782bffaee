"""Wrist force/torque processing: from a raw sensor reading to the paper's h (Eq. 14).

One module (≈ 420 lines) on purpose: one wrist's processor (:class:`WrenchProcessor`: its
bias, payload and filter state) and the bank that runs every wrist's in one compiled call
(:class:`WrenchBank`) share the same compiled arithmetic and the processors' buffers, read in
place.

Reading convention (that of a 6-axis sensor between the arm and the tool): the wrench the
arm exerts on the tool, in the sensor frame, torque about the sensor origin. At rest with
nothing touching the tool it reads the tool's weight held up, +m·g upwards, plus a bias.

An external wrench f_ext applied to the tool (the operator's hand, a held bunch) reads as
−f_ext, so the wrench the robot exerts on the environment, the paper's h = −f_ext, is

    h_f = R f_s − m g↑ − b_f,         h_μ(about S) = R τ_s − (c − S) × m g↑ − b_τ

with R the sensor's rotation (sensor → world), g↑ = (0, 0, 9.81) m/s², c the tool's centre of
mass in the world and b a bias calibrated at rest. Then the moment is moved to the TCP,
μ_TCP = μ_S + (S − TCP) × f, and the result low-pass filtered (first order).

After a grasp, :meth:`WrenchProcessor.tare_payload` stores the held bunch's wrench (measured
at rest, before anyone touches the tool) and subtracts it from then on, as a weight that stays
vertical in the world: a 0.3 kg bunch weighs 2.9 N, right at the release threshold of 3 N,
so without this the release detector would see a permanent "operator".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numba as nb
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.address_table import HoldsAddresses, pointer_intrinsic
from vendemmia.errors import InputError
from vendemmia.geometry import cross3
from vendemmia.validation import FloatArray, as_positive, as_vector, is_plain_float_array

GRAVITY = 9.81  # m/s²


@dataclass(frozen=True)
class ToolInertia:
    """Mass and centre of mass of what hangs beyond the sensor.

    Attributes:
        mass: kg.
        center_of_mass: (3,) m, in the sensor frame.
    """

    mass: float
    center_of_mass: FloatArray

    def __post_init__(self) -> None:
        if not math.isfinite(self.mass) or self.mass < 0:
            raise InputError("mass", f"must be finite and ≥ 0, got {self.mass!r}")
        object.__setattr__(
            self, "center_of_mass", as_vector("center_of_mass", self.center_of_mass, 3)
        )


def tool_inertia_from_model(model: mujoco.MjModel, sensor_site: str) -> ToolInertia:
    """Mass and centre of mass (in the site frame) of the body subtree carrying ``sensor_site``.

    Computed at the model's reference configuration (the tool's own joints, e.g. fingers, at
    their qpos0): what hangs beyond a wrist sensor placed on a joint-less tool body.
    """
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, sensor_site)
    if site < 0:
        raise InputError("sensor_site", f"no site named {sensor_site!r} in the model")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    body = int(model.site_bodyid[site])
    rotation = data.site_xmat[site].reshape(3, 3)
    com_world = data.subtree_com[body]
    com_site = rotation.T @ (com_world - data.site_xpos[site])
    return ToolInertia(float(model.body_subtreemass[body]), com_site)


class WrenchProcessor:
    """Turns one wrist's raw readings into h at the TCP in the world frame, filtered.

    Args:
        tool: the tool's mass and centre of mass (beyond the sensor).
        dt: sample period (s).
        cutoff_hz: corner frequency of the first-order low-pass filter (Hz); ``None``
            disables filtering.

    Its bias, payload and filter state live in buffers that never move (a
    :class:`WrenchBank` reads them in place).
    """

    def __init__(self, tool: ToolInertia, dt: float, cutoff_hz: float | None = 30.0) -> None:
        self.tool = tool
        self.dt = as_positive("dt", dt)
        if cutoff_hz is None:
            alpha = 1.0
        else:
            tau = 1.0 / (2.0 * math.pi * as_positive("cutoff_hz", cutoff_hz))
            alpha = self.dt / (tau + self.dt)
        self._bias = np.zeros(6)
        self._payload_force = np.zeros(3)
        self._payload_moment_arm = np.zeros(3)
        self._center_of_mass = tool.center_of_mass.copy()
        # The filter's state, and [tool weight (N), α, 1 while the filter has no state].
        self._filtered = np.zeros(6)
        self._scalars = np.array([tool.mass * GRAVITY, alpha, 1.0])

    def reset(self) -> None:
        """Forget the filter state (the bias and the payload are kept)."""
        self._scalars[_FIRST] = 1.0

    def _unfiltered(
        self, force: FloatArray, torque: FloatArray, rotation: FloatArray
    ) -> FloatArray:
        """h about the sensor origin, world frame, tool weight and bias removed."""
        out = np.empty(6)
        _wrench_into(
            _plain(force), _plain(torque), _plain(rotation), _ZERO3, _ZERO3,
            self._scalars[_WEIGHT], self._center_of_mass, self._bias, _ZERO3, _ZERO3, out, 1.0,
        )
        return out

    def calibrate_bias(self, force: ArrayLike, torque: ArrayLike, rotation: ArrayLike) -> None:
        """Take the current reading, at rest and untouched, as the sensor's bias."""
        f = as_vector("force", force, 3)
        t = as_vector("torque", torque, 3)
        r = _rotation("rotation", rotation)
        self._bias.fill(0.0)
        self._bias[:] = self._unfiltered(f, t, r)

    def tare_payload(self, force: ArrayLike, torque: ArrayLike, rotation: ArrayLike) -> None:
        """Store a held payload's weight from a reading at rest (call after the grasp)."""
        f = as_vector("force", force, 3)
        t = as_vector("torque", torque, 3)
        r = _rotation("rotation", rotation)
        self.clear_payload()
        wrench = self._unfiltered(f, t, r)
        # The robot holds the payload up: h (robot on environment) is that upward force.
        self._payload_force[:] = wrench[:3]
        norm2 = float(self._payload_force @ self._payload_force)
        if norm2 > 1e-12:
            # Moment arm r with r × F = μ (its component along F is unobservable), kept in
            # the sensor frame: it turns with the tool while the weight stays vertical.
            arm_world = cross3(self._payload_force, wrench[3:]) / norm2
            self._payload_moment_arm[:] = r.T @ arm_world

    def clear_payload(self) -> None:
        """Forget the payload (after the bunch is released)."""
        self._payload_force.fill(0.0)
        self._payload_moment_arm.fill(0.0)
        self.reset()

    @property
    def payload_mass(self) -> float:
        """Mass (kg) of the tared payload, from its weight."""
        return float(np.linalg.norm(self._payload_force)) / GRAVITY

    def _alpha_now(self) -> float:
        """The filter's α for this sample (1 while it has no state); the state starts."""
        scalars = self._scalars
        if scalars[_FIRST]:
            scalars[_FIRST] = 0.0
            return 1.0
        return float(scalars[_ALPHA])

    def process(
        self,
        force: FloatArray,
        torque: FloatArray,
        rotation: FloatArray,
        sensor_position: FloatArray,
        tcp_position: FloatArray,
    ) -> FloatArray:
        """h = [f; μ] (N, N·m) the robot exerts on the environment, world frame, about the TCP.

        Args:
            force, torque: the raw reading (sensor frame).
            rotation: sensor → world rotation matrix at this sample.
            sensor_position, tcp_position: world positions (m) of the sensor and the TCP.
        """
        _wrench_into(
            _plain(force), _plain(torque), _plain(rotation), _plain(sensor_position),
            _plain(tcp_position), self._scalars[_WEIGHT], self._center_of_mass, self._bias,
            self._payload_force, self._payload_moment_arm, self._filtered, self._alpha_now(),
        )
        return self._filtered.copy()

    def process_into(
        self,
        force: FloatArray,
        torque: FloatArray,
        sensor_to_world: FloatArray,
        tcp_position: FloatArray,
        out: FloatArray,
    ) -> None:
        """:meth:`process` with the sensor's 4×4 world pose, writing h into ``out``, a
        writeable C-contiguous float64 (6,) array (float64 C-contiguous inputs are read in
        place). A loop over several wrists is cheaper through a :class:`WrenchBank`.

        Raises:
            InputError: an argument of the wrong shape, or ``out`` of the wrong kind.
        """
        if not (is_plain_float_array(out) and out.shape == (6,)):
            raise InputError("out", "expected a writeable C-contiguous float64 (6,) array")
        f, t, pose, tcp = (_plain(force), _plain(torque), _plain(sensor_to_world),
                           _plain(tcp_position))
        for field, value, shape in (("force", f, (3,)), ("torque", t, (3,)),
                                    ("sensor_to_world", pose, (4, 4)),
                                    ("tcp_position", tcp, (3,))):
            if value.shape != shape:
                raise InputError(field, f"expected shape {shape}, got {value.shape}")
        _wrench_into(
            f, t, pose[:3, :3], pose[:3, 3], tcp, self._scalars[_WEIGHT],
            self._center_of_mass, self._bias, self._payload_force, self._payload_moment_arm,
            self._filtered, self._alpha_now(),
        )
        out[:] = self._filtered

    def _buffers(self) -> tuple[FloatArray, ...]:
        """The buffers a :class:`WrenchBank` reads and writes, in the order its compiled
        call reads them: bias, payload force, payload moment arm, centre of mass, filter
        state, scalars."""
        return (self._bias, self._payload_force, self._payload_moment_arm,
                self._center_of_mass, self._filtered, self._scalars)


# The scalars of a processor: [tool weight (N), filter α, 1 while the filter has no state].
_WEIGHT, _ALPHA, _FIRST = 0, 1, 2


class WrenchBank(HoldsAddresses):
    """Every wrist's :class:`WrenchProcessor`, run in one compiled call per tick.

    Args:
        processors: one per wrist, in the order of the readings given to
            :meth:`process_into`.

    The bank reads the processors' buffers in place (their calibration and payload calls
    still apply); it cannot be copied or pickled.
    """

    def __init__(self, processors: Sequence[WrenchProcessor]) -> None:
        if not processors or not all(isinstance(p, WrenchProcessor) for p in processors):
            raise InputError("processors", "expected one WrenchProcessor or more")
        self.processors = tuple(processors)
        self._addresses = np.array(
            [[b.ctypes.data for b in p._buffers()] for p in self.processors], dtype=np.int64
        )
        self._n = len(self.processors)  # (for the error messages)

    def process_into(self, readings: FloatArray, sensor_poses: FloatArray,
                     tcp_positions: FloatArray, out: FloatArray) -> None:
        """h (N, N·m) of every wrist, world frame, about its TCP, filtered, into ``out``.

        Args:
            readings: (n, 6) the raw readings [force; torque], sensor frames.
            sensor_poses: (n, 4, 4) the sensors' world poses.
            tcp_positions: (n, ≥ 3) whose first three columns are the TCPs' world positions
                (a controller's ``tcp_pose_array`` fits).
            out: (n, 6) writeable C-contiguous float64.

        All four must be writeable C-contiguous float64 arrays.

        Raises:
            InputError: an argument of the wrong kind or shape.
        """
        try:  # the compiled call checks the kinds (its signature) and the shapes
            problem = _process_all(self._addresses, readings, sensor_poses, tcp_positions, out)
        except TypeError:
            problem = -1
        if problem:
            self._raise_for(problem, readings, sensor_poses, tcp_positions, out)

    def _raise_for(self, problem: int, *arrays: object) -> None:
        """Raise the error that names the first array the compiled call could not take
        (``problem``: its 1-based index, or −1 for a kind its signature refuses)."""
        n = self._n
        expected = (("readings", (n, 6)), ("sensor_poses", (n, 4, 4)),
                    ("tcp_positions", (n, None)), ("out", (n, 6)))
        for k, ((field, shape), value) in enumerate(zip(expected, arrays, strict=True)):
            fits = is_plain_float_array(value) and _fits(value.shape, shape)  # type: ignore[union-attr]
            if problem == k + 1 or not fits:
                text = ", ".join("≥ 3" if d is None else str(d) for d in shape)
                raise InputError(field, f"expected a writeable C-contiguous float64 ({text}) "
                                        "array")
        raise InputError("readings", "not accepted")  # pragma: no cover - one names it


def _fits(shape: tuple[int, ...], expected: tuple[int | None, ...]) -> bool:
    """``shape`` is ``expected``, where None stands for a length of at least 3."""
    return len(shape) == len(expected) and all(
        got >= 3 if want is None else got == want
        for got, want in zip(shape, expected, strict=True)
    )


_ZERO3 = np.zeros(3)


def _plain(value: ArrayLike) -> FloatArray:
    """``value`` as a C-contiguous, writeable float64 array: the one kind the compiled kernel
    has a version for (any other would be compiled on first use, for seconds)."""
    if is_plain_float_array(value):
        return value  # type: ignore[return-value]
    return np.array(value, dtype=np.float64, order="C")


@nb.njit(cache=True, nogil=True)
def _wrench_into(
    force: FloatArray,
    torque: FloatArray,
    rotation: FloatArray,
    sensor_position: FloatArray,
    tcp_position: FloatArray,
    weight: float,
    center_of_mass: FloatArray,
    bias: FloatArray,
    payload_force: FloatArray,
    payload_moment_arm: FloatArray,
    out: FloatArray,
    alpha: float,
) -> None:
    """h (N, N·m), world frame, about the TCP, from a raw reading (sensor frame): rotated to
    the world, the tool's weight ``weight`` (N, at ``center_of_mass``, sensor frame), the
    bias and the payload (force, world frame; moment arm, sensor frame) removed, and the
    moment moved from the sensor to the TCP. ``out`` ← out + α (h − out): the first-order
    low-pass (α = 1 writes h itself)."""
    h = np.empty(6)
    f = np.empty(3)
    t = np.empty(3)
    c = np.empty(3)
    a = np.empty(3)
    for i in range(3):
        f[i] = rotation[i, 0] * force[0] + rotation[i, 1] * force[1] + rotation[i, 2] * force[2]
        t[i] = (rotation[i, 0] * torque[0] + rotation[i, 1] * torque[1]
                + rotation[i, 2] * torque[2])
        c[i] = (rotation[i, 0] * center_of_mass[0] + rotation[i, 1] * center_of_mass[1]
                + rotation[i, 2] * center_of_mass[2])
        a[i] = (rotation[i, 0] * payload_moment_arm[0] + rotation[i, 1] * payload_moment_arm[1]
                + rotation[i, 2] * payload_moment_arm[2])
    f[2] -= weight  # the tool's weight, up: (0, 0, m g)
    # The moment of the weight about the sensor: c × (0, 0, m g).
    t[0] -= c[1] * weight
    t[1] += c[0] * weight
    for i in range(3):
        h[i] = f[i] - bias[i] - payload_force[i]
        h[3 + i] = t[i] - bias[3 + i]
    p = payload_force
    h[3] -= a[1] * p[2] - a[2] * p[1]
    h[4] -= a[2] * p[0] - a[0] * p[2]
    h[5] -= a[0] * p[1] - a[1] * p[0]
    d0 = sensor_position[0] - tcp_position[0]
    d1 = sensor_position[1] - tcp_position[1]
    d2 = sensor_position[2] - tcp_position[2]
    f0, f1, f2 = h[0], h[1], h[2]
    h[3] += d1 * f2 - d2 * f1
    h[4] += d2 * f0 - d0 * f2
    h[5] += d0 * f1 - d1 * f0
    for i in range(6):
        if alpha == 1.0:  # (out may hold anything then)
            out[i] = h[i]
        else:
            out[i] += alpha * (h[i] - out[i])


_f64 = pointer_intrinsic(nb.types.float64)


@nb.njit(
    nb.int64(nb.int64[:, ::1], nb.float64[:, ::1], nb.float64[:, :, ::1], nb.float64[:, ::1],
             nb.float64[:, ::1]),
    cache=True, nogil=True,
)
def _process_all(addresses: np.ndarray, readings: FloatArray, poses: FloatArray,
                 tcp: FloatArray, out: FloatArray) -> int:
    """:func:`_wrench_into` for every processor, its buffers at ``addresses`` (one row each,
    in the order of ``WrenchProcessor._buffers``), its filter state copied into ``out``;
    returns 0, or k ≥ 1 when the k-th array (readings, poses, tcp, out) has the wrong shape
    (nothing is written then)."""
    n = addresses.shape[0]
    if readings.shape[0] != n or readings.shape[1] != 6:
        return 1
    if poses.shape[0] != n or poses.shape[1] != 4 or poses.shape[2] != 4:
        return 2
    if tcp.shape[0] != n or tcp.shape[1] < 3:
        return 3
    if out.shape[0] != n or out.shape[1] != 6:
        return 4
    for k in range(n):
        row = addresses[k]
        bias = nb.carray(_f64(row[0]), (6,))
        payload_force = nb.carray(_f64(row[1]), (3,))
        payload_moment_arm = nb.carray(_f64(row[2]), (3,))
        center_of_mass = nb.carray(_f64(row[3]), (3,))
        filtered = nb.carray(_f64(row[4]), (6,))
        scalars = nb.carray(_f64(row[5]), (3,))
        alpha = scalars[1]
        if scalars[2] != 0.0:
            alpha = 1.0
            scalars[2] = 0.0
        _wrench_into(readings[k, :3], readings[k, 3:], poses[k, :3, :3], poses[k, :3, 3],
                     tcp[k, :3], scalars[0], center_of_mass, bias, payload_force,
                     payload_moment_arm, filtered, alpha)
        for i in range(6):
            out[k, i] = filtered[i]
    return 0


def _rotation(field: str, value: ArrayLike) -> FloatArray:
    matrix = np.asarray(value, dtype=float)
    if matrix.shape != (3, 3) or not np.isfinite(matrix).all():
        raise InputError(field, "expected a finite 3×3 rotation matrix")
    if np.abs(matrix @ matrix.T - np.eye(3)).max() > 1e-6:
        raise InputError(field, "not a rotation matrix (RᵀR ≠ I)")
    return matrix
