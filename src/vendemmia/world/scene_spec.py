"""What a generated scene is made of: the scenarios and the specs of the bunches, leaves,
canes, posts, crate, lighting and the whole scene (``SceneSpec``), plain frozen data.

``world/scenario.py`` draws them from a scenario and a seed (and re-exports every name here);
``world/mjcf.py`` turns a ``SceneSpec`` into the MuJoCo model. World frame, z up, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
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
