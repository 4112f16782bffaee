"""The parts of a generated scene, each drawn from the scene's Generator: a bunch (its
berries, peduncle, colours and the wrist viewpoints that see it), the shoot it hangs from, the
leaves that hide it, and the rotations and clear zones the placing uses.

``world/scenario.py``'s ``generate_scene`` calls these in a fixed order (the draws' order is
part of the scene: the same (scenario, seed) gives the same scene, bit for bit). World frame,
z up, metres.
"""

from __future__ import annotations

import math

import numpy as np

from vendemmia.geometry import point_segment_distance
from vendemmia.validation import FloatArray
from vendemmia.world.scene_spec import CORDON_HEIGHT, BunchSpec, CaneSpec, LeafSpec


def _rot_z(yaw: float) -> FloatArray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _quat_from_matrix(r: FloatArray) -> FloatArray:
    # Local import keeps this module free of anything but NumPy and the package's geometry.
    from vendemmia.geometry import matrix_to_quat

    return matrix_to_quat(r)


def _leaf_rotation(normal: FloatArray, spin: float) -> FloatArray:
    """Rotation whose z axis is ``normal`` (the leaf's thin axis), spun by ``spin``."""
    z = normal / np.linalg.norm(normal)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    base = np.column_stack([x, y, z])
    return base @ _rot_z(spin)


class _ClearZones:
    """Capsule-shaped lines of sight that leaves and bunches must not enter."""

    def __init__(self) -> None:
        self._zones: list[tuple[FloatArray, FloatArray, float]] = []

    def add(self, eye: FloatArray, target: FloatArray, radius: float) -> None:
        self._zones.append((np.asarray(eye, float), np.asarray(target, float), radius))

    def add_peduncle(self, eye: FloatArray, bunch_attach: FloatArray, length: float,
                     radius: float) -> None:
        for f in (0.0, 0.35, 0.7, 1.0):
            self.add(eye, bunch_attach - np.array([0.0, 0.0, f * length]), radius)

    def blocked(self, center: FloatArray, size: float) -> bool:
        return any(point_segment_distance(center, a, b) < size + r for a, b, r in self._zones)


# --------------------------------------------------------------------------------------------
# Colours

_VARIETIES: dict[str, tuple[tuple[float, float, float], float]] = {
    # name: (base RGB, per-berry jitter)
    "black": ((0.16, 0.07, 0.17), 0.03),
    "red": ((0.52, 0.12, 0.20), 0.05),
    "pink": ((0.66, 0.30, 0.36), 0.05),
    "white": ((0.62, 0.72, 0.33), 0.04),
    "yellow-green": ((0.74, 0.76, 0.36), 0.04),
}


def _bunch_colors(rng: np.random.Generator, variety: str, n: int) -> tuple[FloatArray, FloatArray]:
    base, jitter = _VARIETIES[variety]
    tint = np.asarray(base) * rng.uniform(0.85, 1.12) + rng.normal(0.0, 0.02, 3)
    berries = np.clip(tint + rng.normal(0.0, jitter, (n, 3)), 0.02, 0.95)
    peduncle = np.clip(
        np.array([0.45, 0.42, 0.20]) + rng.normal(0.0, 0.03, 3), 0.1, 0.8
    )
    return berries, peduncle


def _leaf_color(rng: np.random.Generator) -> FloatArray:
    base = np.array([0.20, 0.46, 0.12])
    if rng.random() < 0.12:  # a yellowing leaf
        base = np.array([0.45, 0.52, 0.15])
    return np.clip(base * rng.uniform(0.75, 1.2) + rng.normal(0.0, 0.025, 3), 0.02, 0.9)


# --------------------------------------------------------------------------------------------
# Bunches


def _make_berries(
    rng: np.random.Generator, mass: float
) -> tuple[FloatArray, FloatArray, float]:
    """Berry centres (bunch frame, hanging along −z), radii and the rachis length.

    Berries sit mostly on the surface of a cone-like envelope (a real bunch is compact and
    only its outer berries are seen); 30–54 spheres depending on the mass.
    """
    n = int(np.clip(round(30 + 24 * (mass - 0.15) / 0.45), 30, 54))
    r_mean = float(np.clip(0.0105 + 0.004 * (mass - 0.15) / 0.45 + rng.normal(0, 0.0006),
                           0.009, 0.0155))
    radii = r_mean * rng.uniform(0.88, 1.1, n)
    shape = str(rng.choice(["conical", "cylindrical", "winged"], p=[0.5, 0.25, 0.25]))
    volume = mass / 1000.0 / 0.55  # m³ of envelope at 55 % packing of berries of ~1000 kg/m³
    length = float(np.clip((volume * 14.0) ** (1 / 3) * rng.uniform(0.9, 1.15), 0.1, 0.28))
    taper = {"conical": 0.7, "cylindrical": 0.3, "winged": 0.65}[shape]
    # Envelope R(t) = r_top (1 − taper t): volume = π r_top² L (1 − taper + taper²/3).
    shape_factor = 1.0 - taper + taper**2 / 3.0
    r_top = float(np.clip(math.sqrt(volume / (math.pi * length * shape_factor)), 0.035, 0.075))
    wing_dir = rng.uniform(0.0, 2.0 * math.pi)
    positions = np.zeros((n, 3))
    golden = math.pi * (3.0 - math.sqrt(5.0))
    # Berry height parameter t ∈ [0, 1] (0 = top): more berries where the bunch is wider.
    ts = np.sort(rng.random(n) ** (1.0 + taper))
    for i in range(n):
        best_p, best_gap = None, -np.inf
        for attempt in range(24):
            t = float(np.clip(ts[i] + rng.normal(0.0, 0.03 * attempt / 6), 0.0, 1.0))
            env = max(r_top * (1.0 - taper * t) - 0.6 * radii[i], 0.2 * radii[i])
            rho = env * (1.0 if rng.random() < 0.85 else rng.uniform(0.3, 0.8))
            ang = golden * i + rng.normal(0.0, 0.5 + 0.1 * attempt)
            p = np.array([rho * math.cos(ang), rho * math.sin(ang),
                          -(0.8 * radii[i] + t * (length - 1.6 * radii[i]))])
            if shape == "winged" and t < 0.3 and math.cos(ang - wing_dir) > 0.3:
                p[:2] *= 1.6
            if i == 0:
                best_p = p
                break
            gap = float((np.linalg.norm(positions[:i] - p, axis=1) - radii[:i] - radii[i]).min())
            if gap > best_gap:
                best_p, best_gap = p, gap
            if gap > -0.25 * radii[i]:
                break
        positions[i] = best_p
    # Centre the berries' mass on the rachis so the bunch hangs straight.
    w = radii**3
    positions[:, :2] -= (positions[:, :2] * w[:, None]).sum(0) / w.sum()
    return positions, radii, length


def _make_bunch(
    rng: np.random.Generator,
    index: int,
    case: str,
    attach: FloatArray,
    variety: str,
    wrist_dir: FloatArray,
) -> BunchSpec:
    mass = float(rng.uniform(0.15, 0.6))
    positions, radii, rachis = _make_berries(rng, mass)
    berries, peduncle = _bunch_colors(rng, variety, len(radii))
    return BunchSpec(
        index=index,
        name=f"bunch{index}",
        case=case,
        attach=np.asarray(attach, dtype=float),
        peduncle_length=float(rng.uniform(0.06, 0.085)),
        peduncle_radius=float(rng.uniform(0.0032, 0.0042)),
        yaw=float(rng.uniform(-math.pi, math.pi)),
        mass=mass,
        peduncle_mass=0.006,
        rachis_length=rachis,
        berry_positions=positions,
        berry_radii=radii,
        berry_colors=berries,
        peduncle_color=peduncle,
        variety=variety,
        wrist_view_dir=np.asarray(wrist_dir, dtype=float),
    )


def _toward_robot(point: FloatArray) -> FloatArray:
    d = np.array([-point[0], -point[1], 0.0])
    return d / np.linalg.norm(d)


def _side_view_dir(rng: np.random.Generator, point: FloatArray) -> FloatArray:
    """A direction toward the robot turned 45–60° sideways and slightly up."""
    base = _toward_robot(point)
    sign = -1.0 if point[1] > 0.0 else 1.0  # turn toward the row's centre ... then the robot
    if rng.random() < 0.25:
        sign = -sign
    az = sign * math.radians(rng.uniform(48.0, 58.0))
    el = math.radians(rng.uniform(-5.0, 12.0))
    d = _rot_z(az) @ base
    d = math.cos(el) * d + math.sin(el) * np.array([0.0, 0.0, 1.0])
    return d / np.linalg.norm(d)


def _wrist_candidates(point: FloatArray) -> list[FloatArray]:
    """Directions from a peduncle toward wrist viewpoints the robot could use."""
    base = _toward_robot(point)
    out = []
    for az in (-60.0, -45.0, -30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 60.0):
        for el in (-25.0, 0.0, 20.0, 40.0):
            d = _rot_z(math.radians(az)) @ base
            e = math.radians(el)
            d = math.cos(e) * d + math.sin(e) * np.array([0.0, 0.0, 1.0])
            out.append(d / np.linalg.norm(d))
    return out


def _cane_color(rng: np.random.Generator) -> FloatArray:
    return np.clip(np.array([0.42, 0.32, 0.17]) + rng.normal(0.0, 0.03, 3), 0.05, 0.9)


def _shoot_for(rng: np.random.Generator, bunch: BunchSpec, row_x: float) -> list[CaneSpec]:
    """The shoot a bunch hangs from: from the cordon, down through the attach point, beyond."""
    r = float(rng.uniform(0.006, 0.009))
    a = bunch.attach + np.array([r + bunch.peduncle_radius, 0.0, 0.0])  # cane axis behind
    side = 1.0 if rng.random() < 0.5 else -1.0
    start = np.array([row_x, a[1] + side * rng.uniform(0.12, 0.22), CORDON_HEIGHT + 0.02])
    direction = a - start
    direction /= np.linalg.norm(direction)
    end = a + direction * rng.uniform(0.08, 0.14)
    color = _cane_color(rng)
    return [CaneSpec(start, a, r, color), CaneSpec(a, end, r * 0.9, color)]


def _occluder(
    rng: np.random.Generator, bunch: BunchSpec, eye: FloatArray, distance: float, size: float
) -> LeafSpec:
    """A leaf across the line of sight from ``eye`` to the peduncle, ``distance`` in front."""
    p = bunch.peduncle_center
    d = eye - p
    d /= np.linalg.norm(d)
    center = p + distance * d
    rot = _leaf_rotation(d + rng.normal(0.0, 0.08, 3), float(rng.uniform(0.0, math.pi)))
    radii = np.array([size * rng.uniform(1.0, 1.15), size, 0.0025])
    return LeafSpec(center, _quat_from_matrix(rot), radii, _leaf_color(rng), role="occluder")


def _leaf_cup(rng: np.random.Generator, bunch: BunchSpec, eye: FloatArray) -> list[LeafSpec]:
    """Leaves wrapped around a peduncle: hide it from the head and every wrist viewpoint."""
    p = bunch.peduncle_center
    base = _toward_robot(p)
    out = []
    for az, el, dist, size in (
        (0.0, 0.0, 0.075, 0.085),
        (-55.0, 5.0, 0.07, 0.085),
        (55.0, 5.0, 0.07, 0.085),
        (0.0, 45.0, 0.075, 0.085),
        (-40.0, 40.0, 0.075, 0.075),
        (40.0, 40.0, 0.075, 0.075),
    ):
        d = _rot_z(math.radians(az + rng.normal(0.0, 4.0))) @ base
        e = math.radians(el + rng.normal(0.0, 4.0))
        d = math.cos(e) * d + math.sin(e) * np.array([0.0, 0.0, 1.0])
        center = p + dist * d
        rot = _leaf_rotation(d + rng.normal(0.0, 0.05, 3), float(rng.uniform(0.0, math.pi)))
        radii = np.array([size * rng.uniform(1.0, 1.12), size, 0.0025])
        out.append(LeafSpec(center, _quat_from_matrix(rot), radii, _leaf_color(rng),
                            role="occluder"))
    # And one hiding it from the head's current line of sight, a little farther out.
    out.append(_occluder(rng, bunch, eye, 0.14, 0.07))
    return out
