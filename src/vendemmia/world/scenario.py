"""Scene generation: a row of table grapes in front of the robot, from a scenario and a seed.

Pure NumPy, deterministic: every random draw comes from one ``numpy.random.Generator`` seeded
from ``(scenario, seed)``, so the same pair gives the same :class:`SceneSpec`, bit for bit.

Layout (world frame, z up; the robot stands at the origin facing +x):

- a vine row running along y: wooden posts at x ≈ ``row_x`` (0.82–0.90 m), trellis wires at
  1.75 m and 1.95 m, a woody cordon along the lower wire, and green-brown shoots ("canes")
  hanging from the cordon toward the robot;
- bunches (0.15–0.6 kg, 20–40 berries around a rachis) hanging from a shoot by a flexible
  peduncle; the peduncle's cut point (1.5 cm below the cane) lies at 1.28–1.52 m height and
  0.68–0.84 m in front of the robot; bunches hang 0.55–0.95 m in front of the base;
- leaves (flattened ellipsoids, 12–20 cm across) in the canopy, some placed on purpose to hide
  a peduncle from the head camera, or from every viewpoint;
- an open harvest crate on a stand at the robot's right, within reach of the right arm.

Scenarios (:class:`Scenario`), each about the *target* bunch (``SceneSpec.target``):

- ``visible``: its peduncle is in clear view of the head camera;
- ``wrist``: a leaf hides it from the head, but a wrist camera brought ≈ 0.3 m from it, from
  the side (``BunchSpec.wrist_view_dir``), sees it;
- ``occluded``: leaves wrap it: hidden from the head and from every wrist viewpoint, only the
  operator can find it (the paper's experiment);
- ``multi``: 4–6 bunches with mixed cases, some overlapping in the head's view;
- ``absent``: as ``occluded``, and the simulated operator never comes.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from vendemmia.errors import InputError
from vendemmia.validation import FloatArray

if TYPE_CHECKING:
    from vendemmia.world.look import SceneLook


class Scenario(StrEnum):
    """The world's test scenarios (see module docstring)."""

    VISIBLE = "visible"
    WRIST = "wrist"
    OCCLUDED = "occluded"
    MULTI = "multi"
    ABSENT = "absent"

    @classmethod
    def parse(cls, value: Scenario | str, field_name: str = "scenario") -> Scenario:
        """Return the scenario named ``value``; raise InputError naming ``field_name``."""
        if isinstance(value, Scenario):
            return value
        if isinstance(value, str):
            try:
                return cls(value.strip().lower())
            except ValueError:
                pass
        names = ", ".join(s.value for s in cls)
        raise InputError(field_name, f"unknown scenario {value!r} (expected one of {names})")


SCENARIO_NAMES: tuple[str, ...] = tuple(s.value for s in Scenario)

# Visibility cases of a single bunch.
CASE_VISIBLE = "visible"
CASE_WRIST = "wrist"
CASE_OCCLUDED = "occluded"

# Where the head camera is, approximately, when the head looks at a bunch (torso lift ≈ 0.1–0.2
# m). Used only to place leaves; the true camera pose comes from the simulation.
HEAD_TILT_AXIS = np.array([0.02, 0.0, 1.45])
HEAD_CAMERA_OFFSET = 0.103
WRIST_VIEW_DISTANCE = 0.3

CORDON_HEIGHT = 1.75
UPPER_WIRE_HEIGHT = 1.95
CUT_BELOW_CANE = 0.015  # m: the cut point lies this far down the peduncle from the cane


@dataclass(frozen=True)
class BunchSpec:
    """One grape bunch and its peduncle, at rest, as generated.

    The bunch frame has its origin at the top of the rachis (where the peduncle joins), z up
    (the bunch hangs along −z) and is rotated by ``yaw`` about the world z axis.

    Attributes:
        index: position in ``SceneSpec.bunches``.
        name: MJCF prefix, ``bunch{index}``.
        case: visibility case, ``"visible"``, ``"wrist"`` or ``"occluded"``.
        attach: (3,) world point where the peduncle meets the cane (the connect anchor).
        peduncle_length: m, from the cane to the top of the rachis (3 equal capsules).
        peduncle_radius: m.
        yaw: rad, rotation of the bunch about the vertical.
        mass: kg, berries + rachis (the peduncle adds ``peduncle_mass``).
        peduncle_mass: kg, the three capsules together.
        rachis_length: m.
        berry_positions: (N, 3) berry centres in the bunch frame.
        berry_radii: (N,) m.
        berry_colors: (N, 3) RGB in [0, 1].
        peduncle_color: (3,) RGB.
        variety: name of the colour variety (e.g. "black").
        wrist_view_dir: (3,) unit vector from the cut point toward a wrist-camera viewpoint
            that sees the peduncle (``wrist`` case), else the direction toward the robot.
    """

    index: int
    name: str
    case: str
    attach: FloatArray
    peduncle_length: float
    peduncle_radius: float
    yaw: float
    mass: float
    peduncle_mass: float
    rachis_length: float
    berry_positions: FloatArray
    berry_radii: FloatArray
    berry_colors: FloatArray
    peduncle_color: FloatArray
    variety: str
    wrist_view_dir: FloatArray

    @property
    def cut_point(self) -> FloatArray:
        """World point on the peduncle, near the cane, where a cut frees the bunch (at rest)."""
        return self.attach - np.array([0.0, 0.0, CUT_BELOW_CANE])

    @property
    def top(self) -> FloatArray:
        """World position of the top of the rachis (the bunch body's origin) at rest."""
        return self.attach - np.array([0.0, 0.0, self.peduncle_length])

    @property
    def peduncle_center(self) -> FloatArray:
        """Middle of the peduncle at rest."""
        return self.attach - np.array([0.0, 0.0, 0.5 * self.peduncle_length])

    @property
    def bounding_radius(self) -> float:
        """Radius of the bunch's horizontal extent (m)."""
        xy = np.linalg.norm(self.berry_positions[:, :2], axis=1) + self.berry_radii
        return float(xy.max())

    @property
    def center(self) -> FloatArray:
        """World position of the berries' centroid at rest."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return self.top + rot @ self.berry_positions.mean(axis=0)


@dataclass(frozen=True)
class LeafSpec:
    """A leaf: a flattened ellipsoid (visual only, it never collides).

    Attributes:
        center: (3,) world position.
        quat: (4,) orientation (w, x, y, z); the leaf's thin axis is its local z.
        radii: (3,) semi-axes (m), the last one the thickness.
        color: (3,) RGB.
        role: ``"canopy"`` (random), ``"occluder"`` (hides a peduncle on purpose).
    """

    center: FloatArray
    quat: FloatArray
    radii: FloatArray
    color: FloatArray
    role: str = "canopy"


@dataclass(frozen=True)
class CaneSpec:
    """A woody cane, shoot or cordon segment (a capsule, visual only)."""

    start: FloatArray
    end: FloatArray
    radius: float
    color: FloatArray


@dataclass(frozen=True)
class PostSpec:
    """A trellis post (a colliding cylinder standing on the ground)."""

    position: FloatArray  # (2,) x, y
    radius: float
    height: float


@dataclass(frozen=True)
class ContainerSpec:
    """An open harvest crate on a stand.

    Attributes:
        center: (2,) x, y of the crate's centre.
        floor_height: z of the inside floor's top surface (m).
        inner_half: (2,) inner half-sizes in x and y (m).
        wall_height: height of the walls above the floor (m).
        wall_thickness: m.
        color: (3,) RGB.
    """

    center: FloatArray
    floor_height: float
    inner_half: FloatArray
    wall_height: float
    wall_thickness: float
    color: FloatArray

    def contains(self, point: FloatArray, margin: float = 0.0) -> bool:
        """Whether ``point`` is inside the crate's inner volume (shrunk by ``margin``)."""
        p = np.asarray(point, dtype=float)
        inside_xy = bool(np.all(np.abs(p[:2] - self.center) <= self.inner_half - margin))
        return inside_xy and self.floor_height - 0.01 <= p[2] <= self.top_height

    @property
    def top_height(self) -> float:
        """z of the rim."""
        return self.floor_height + self.wall_height


@dataclass(frozen=True)
class LightingSpec:
    """The sun (a directional light) and the ambient light."""

    sun_direction: FloatArray  # (3,) unit, direction the light travels
    sun_diffuse: float
    ambient: float
    headlight: float
    sky_top: FloatArray
    sky_bottom: FloatArray
    ground_color: FloatArray


@dataclass(frozen=True)
class SceneSpec:
    """Everything needed to build the vineyard scene (see module docstring).

    Attributes:
        scenario: the scenario it was generated for.
        seed: the seed.
        row_x: x of the cordon (m).
        bunches: the bunches; ``target`` indexes the bunch the scenario is about.
        target: index of the target bunch.
        leaves, canes, posts: the vine row.
        wires: (start, end, radius) of the trellis wires.
        container: the harvest crate.
        lighting: light and colours.
        operator_present: False for ``absent``: the simulated operator never comes.
        look: what the scene looks like beyond its physics (:mod:`vendemmia.world.look`,
            drawn from a generator of its own); None draws the schematic look (spheres,
            disc leaves, a checkered ground).
    """

    scenario: Scenario
    seed: int
    row_x: float
    bunches: tuple[BunchSpec, ...]
    target: int
    leaves: tuple[LeafSpec, ...]
    canes: tuple[CaneSpec, ...]
    posts: tuple[PostSpec, ...]
    wires: tuple[tuple[FloatArray, FloatArray, float], ...]
    container: ContainerSpec
    lighting: LightingSpec
    operator_present: bool = True
    notes: dict[str, float] = field(default_factory=dict)
    look: SceneLook | None = None


# --------------------------------------------------------------------------------------------
# Helpers


def scenario_rng(scenario: Scenario | str, seed: int) -> np.random.Generator:
    """The Generator of a (scenario, seed) pair (stable across runs and machines)."""
    sc = Scenario.parse(scenario)
    digest = hashlib.sha256(f"vendemmia-world:{sc.value}:{int(seed)}".encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputError("seed", f"expected an integer, got {type(seed).__name__}")
    if seed < 0:
        raise InputError("seed", f"must be >= 0, got {seed}")
    return int(seed)


def head_eye_estimate(target: FloatArray, lift: float = 0.15) -> FloatArray:
    """Approximate head camera position when the head looks at ``target``."""
    axis = HEAD_TILT_AXIS + np.array([0.0, 0.0, lift - 0.15])
    d = np.asarray(target, dtype=float) - axis
    d /= np.linalg.norm(d)
    return axis + HEAD_CAMERA_OFFSET * d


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


def _segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> float:
    ab = b - a
    t = float(np.clip((p - a) @ ab / max(ab @ ab, 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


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
        return any(_segment_distance(center, a, b) < size + r for a, b, r in self._zones)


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


# --------------------------------------------------------------------------------------------
# The generator


def generate_scene(scenario: Scenario | str, seed: int) -> SceneSpec:
    """Generate the scene of ``scenario`` (a :class:`Scenario` or its name) for ``seed`` ≥ 0."""
    sc = Scenario.parse(scenario)
    seed = _check_seed(seed)
    rng = scenario_rng(sc, seed)

    row_x = float(rng.uniform(0.82, 0.90))
    variety = str(rng.choice(list(_VARIETIES)))

    # ---- cases and lateral slots of the bunches
    if sc is Scenario.MULTI:
        count = int(rng.integers(4, 7))
        cases = [CASE_VISIBLE, CASE_WRIST, CASE_OCCLUDED]
        cases += [str(c) for c in rng.choice(
            [CASE_VISIBLE, CASE_VISIBLE, CASE_WRIST, CASE_OCCLUDED], size=count - 3)]
        rng.shuffle(cases)
        ys = np.sort(rng.uniform(-0.42, 0.42, count))
        # Push apart to at least 0.12 m, but let some pairs overlap in view (different depth).
        for i in range(1, count):
            ys[i] = max(ys[i], ys[i - 1] + 0.12)
        ys -= 0.5 * (ys[0] + ys[-1])
        target = int(np.argmin(np.abs(ys + 0.1)))
    else:
        case = {
            Scenario.VISIBLE: CASE_VISIBLE,
            Scenario.WRIST: CASE_WRIST,
            Scenario.OCCLUDED: CASE_OCCLUDED,
            Scenario.ABSENT: CASE_OCCLUDED,
        }[sc]
        y_target = float(rng.uniform(-0.2, 0.05))
        others = []
        for side in (-1.0, 1.0):
            if rng.random() < 0.75:
                others.append(y_target + side * rng.uniform(0.3, 0.45))
        ys = np.array(sorted([y_target, *others]))
        cases = [case if abs(y - y_target) < 1e-12 else
                 str(rng.choice([CASE_VISIBLE, CASE_WRIST, CASE_OCCLUDED])) for y in ys]
        target = int(np.argmin(np.abs(ys - y_target)))

    # ---- attachment points (on the shoot, toward the robot)
    attaches = []
    for i, y in enumerate(ys):
        x = row_x - float(rng.uniform(0.03, 0.14))
        z = float(rng.uniform(1.30, 1.52)) + CUT_BELOW_CANE
        if sc is Scenario.MULTI and i > 0 and rng.random() < 0.4:
            x = min(row_x - 0.01, x + 0.08)  # set back: overlaps its neighbour in view
        attaches.append(np.array([x, float(y), z]))

    bunches: list[BunchSpec] = []
    for i, (a, case) in enumerate(zip(attaches, cases, strict=True)):
        wrist_dir = _side_view_dir(rng, a) if case == CASE_WRIST else _toward_robot(a)
        bunches.append(_make_bunch(rng, i, case, a, variety, wrist_dir))

    # ---- in multi, a bunch hanging in front of a 'visible' peduncle makes it occluded
    for o in list(bunches):
        if o.case != CASE_VISIBLE:
            continue
        eye = head_eye_estimate(o.peduncle_center)
        for b in bunches:
            if b.index != o.index and (
                _segment_distance(b.center, eye, o.peduncle_center) < b.bounding_radius + 0.01
                or _segment_distance(b.top, eye, o.attach) < b.bounding_radius + 0.01
            ):
                bunches[o.index] = replace(o, case=CASE_OCCLUDED)
                break

    # ---- lines of sight that must stay clear, and leaves that must be there
    clear = _ClearZones()
    leaves: list[LeafSpec] = []
    for b in bunches:
        eye = head_eye_estimate(b.peduncle_center)
        if b.case == CASE_VISIBLE:
            for lift in (0.05, 0.15, 0.3):
                clear.add_peduncle(head_eye_estimate(b.peduncle_center, lift), b.attach,
                                   b.peduncle_length, 0.012)
        elif b.case == CASE_WRIST:
            cam = b.peduncle_center + WRIST_VIEW_DISTANCE * b.wrist_view_dir
            clear.add_peduncle(cam, b.attach, b.peduncle_length, 0.03)
            leaves.append(_occluder(rng, b, eye, 0.12, 0.075))
        else:
            leaves.extend(_leaf_cup(rng, b, eye))
        # Keep the berries mostly in view of the head (perception must find the bunch).
        clear.add(eye, b.center, 0.02)

    # ---- canopy leaves: a dense layer at the wires, thinning out down to the bunches
    n_leaves = int(rng.integers(34, 46))
    tries = 0
    while sum(1 for leaf in leaves if leaf.role == "canopy") < n_leaves and tries < 3000:
        tries += 1
        z = float(UPPER_WIRE_HEIGHT - abs(rng.normal(0.0, 0.28)))
        if z < 1.2:
            continue
        center = np.array([row_x + rng.uniform(-0.2, 0.12), rng.uniform(-1.1, 1.1), z])
        size = float(rng.uniform(0.06, 0.09))
        if clear.blocked(center, size):
            continue
        normal = np.array([-1.0, 0.0, 0.0]) + rng.normal(0.0, 0.45, 3)
        normal[2] += 0.3 if z > 1.7 else 0.0
        rot = _leaf_rotation(normal, float(rng.uniform(0.0, math.pi)))
        leaves.append(
            LeafSpec(center, _quat_from_matrix(rot),
                     np.array([size, size * rng.uniform(0.8, 1.0), 0.0025]), _leaf_color(rng))
        )

    # ---- the row: posts, wires, cordon, shoots
    posts = []
    for y in (-1.6, 1.6):
        posts.append(PostSpec(np.array([row_x + 0.06, y + rng.uniform(-0.15, 0.15)]),
                              float(rng.uniform(0.035, 0.045)), 2.05))
    wires = tuple(
        (np.array([row_x + 0.04, -2.0, h]), np.array([row_x + 0.04, 2.0, h]), 0.0018)
        for h in (CORDON_HEIGHT, UPPER_WIRE_HEIGHT)
    )
    canes: list[CaneSpec] = []
    cordon_color = np.array([0.33, 0.24, 0.15])
    ys_c = np.linspace(-1.8, 1.8, 10)
    pts = [np.array([row_x + rng.normal(0, 0.01), y, CORDON_HEIGHT + 0.02 + rng.normal(0, 0.01)])
           for y in ys_c]
    for a, b in itertools.pairwise(pts):
        canes.append(CaneSpec(a, b, 0.022, cordon_color))
    for b in bunches:
        canes.extend(_shoot_for(rng, b, row_x))
    for _ in range(int(rng.integers(5, 9))):  # shoots without bunches
        y = float(rng.uniform(-1.4, 1.4))
        if min(abs(y - bb.attach[1]) for bb in bunches) < 0.12:
            continue
        start = np.array([row_x, y, CORDON_HEIGHT + 0.02])
        end = start + np.array([rng.uniform(-0.25, -0.1), rng.uniform(-0.3, 0.3),
                                rng.uniform(-0.45, -0.2)])
        if clear.blocked(0.5 * (start + end), 0.05):
            continue
        canes.append(CaneSpec(start, end, float(rng.uniform(0.006, 0.009)), _cane_color(rng)))

    container = ContainerSpec(
        center=np.array([0.28 + rng.uniform(-0.03, 0.03), -0.68 + rng.uniform(-0.03, 0.03)]),
        floor_height=0.55,
        inner_half=np.array([0.19, 0.15]),
        wall_height=0.22,
        wall_thickness=0.012,
        color=np.array(
            [(0.1, 0.35, 0.15), (0.12, 0.15, 0.45), (0.15, 0.15, 0.15), (0.7, 0.25, 0.1)][
                int(rng.integers(0, 4))
            ]
        ),
    )

    az = rng.uniform(0.0, 2 * math.pi)
    el = math.radians(rng.uniform(35.0, 75.0))
    sun = -np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    lighting = LightingSpec(
        sun_direction=sun,
        sun_diffuse=float(rng.uniform(0.55, 0.8)),
        ambient=float(rng.uniform(0.25, 0.4)),
        headlight=float(rng.uniform(0.1, 0.2)),
        sky_top=np.array([0.45, 0.62, 0.85]) * rng.uniform(0.9, 1.05),
        sky_bottom=np.array([0.82, 0.86, 0.9]) * rng.uniform(0.9, 1.05),
        ground_color=np.array([0.42, 0.36, 0.26]) * rng.uniform(0.85, 1.1),
    )

    # The look last, from its own generator: the scene's physics above is unchanged by it.
    from vendemmia.world.look import look_rng, make_scene_look

    look = make_scene_look(look_rng(sc.value, seed), row_x, tuple(bunches), clear)
    return SceneSpec(
        look=look,
        scenario=sc,
        seed=seed,
        row_x=row_x,
        bunches=tuple(bunches),
        target=target,
        leaves=tuple(leaves),
        canes=tuple(canes),
        posts=tuple(posts),
        wires=wires,
        container=container,
        lighting=lighting,
        operator_present=sc is not Scenario.ABSENT,
    )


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
