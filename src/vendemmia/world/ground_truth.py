"""Ground truth of the bunches, for evaluation only (perception and control never read it).

``extract_ground_truth`` reads the live simulation: the bunch's pose, mass, the peduncle's
current segment end points and the cut point (on the peduncle, ``CUT_BELOW_CANE`` from the
cane end of its top segment), whether it is still attached, held or harvested.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from vendemmia.validation import FloatArray
from vendemmia.world.mjcf import PEDUNCLE_SEGMENTS
from vendemmia.world.scenario import CUT_BELOW_CANE, SceneSpec


@dataclass(frozen=True)
class BunchTruth:
    """The true state of one bunch.

    Attributes:
        index: bunch index; ``name`` its MJCF prefix.
        case: visibility case it was generated with (visible / wrist / occluded).
        position: (3,) world position of the top of the rachis (the bunch body's origin).
        quat: (4,) bunch body orientation (w, x, y, z).
        center: (3,) world centroid of the berries.
        mass: kg of the bunch (berries + rachis); ``peduncle_mass`` the peduncle's.
        cut_point: (3,) world point on the peduncle near the cane where a cut frees it.
        attach_point: (3,) where the peduncle meets the cane.
        peduncle: (4, 3) end points of the three peduncle segments, from the cane down.
        peduncle_radius: m.
        attached, held_by, harvested: its status; ``torn``: its peduncle tore (damaged).
        bounding_radius: m, the bunch's horizontal extent; ``length`` its height (m).
    """

    index: int
    name: str
    case: str
    position: FloatArray
    quat: FloatArray
    center: FloatArray
    mass: float
    peduncle_mass: float
    cut_point: FloatArray
    attach_point: FloatArray
    peduncle: FloatArray
    peduncle_radius: float
    attached: bool
    held_by: str | None
    harvested: bool
    bounding_radius: float
    length: float
    torn: bool = False


@dataclass(frozen=True)
class GroundTruth:
    """Every bunch's truth, the target's index, the container and the time."""

    time: float
    bunches: tuple[BunchTruth, ...]
    target: int
    container_center: FloatArray
    container_inner_half: FloatArray
    container_floor: float
    container_top: float
    scenario: str
    seed: int

    @property
    def target_bunch(self) -> BunchTruth:
        """The bunch the scenario is about."""
        return self.bunches[self.target]


def peduncle_points(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> FloatArray:
    """(4, 3) current end points of bunch ``name``'s peduncle, from the cane end down.

    The top end is the ``{name}_attach`` site; each segment's body origin (its ball joint) is
    its lower end.
    """
    points = [data.site_xpos[model.site(f"{name}_attach").id]]
    for j in range(PEDUNCLE_SEGMENTS):
        points.append(data.xpos[model.body(f"{name}_ped{j}").id])
    return np.array(points)


def cut_point(peduncle: FloatArray) -> FloatArray:
    """(3,) world point where a cut frees the bunch: ``CUT_BELOW_CANE`` (m) from the cane end
    of the top segment of ``peduncle`` ((4, 3), :func:`peduncle_points`), along it."""
    direction = peduncle[1] - peduncle[0]
    direction /= max(float(np.linalg.norm(direction)), 1e-12)
    return peduncle[0] + CUT_BELOW_CANE * direction


def extract_ground_truth(
    spec: SceneSpec,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    attached: list[bool],
    held: dict[str, int | None],
    harvested: set[int],
    torn: set[int] | None = None,
) -> GroundTruth:
    """Build the ground truth from the live simulation."""
    bunches = []
    holders = {v: k for k, v in held.items() if v is not None}
    for b in spec.bunches:
        body = model.body(b.name).id
        ped = peduncle_points(model, data, b.name)
        rot = data.xmat[body].reshape(3, 3)
        berries = data.xpos[body] + b.berry_positions.mean(axis=0) @ rot.T
        bunches.append(
            BunchTruth(
                index=b.index,
                name=b.name,
                case=b.case,
                position=data.xpos[body].copy(),
                quat=data.xquat[body].copy(),
                center=berries,
                mass=b.mass,
                peduncle_mass=b.peduncle_mass,
                cut_point=cut_point(ped),
                attach_point=ped[0].copy(),
                peduncle=ped,
                peduncle_radius=b.peduncle_radius,
                attached=attached[b.index],
                held_by=holders.get(b.index),
                harvested=b.index in harvested,
                bounding_radius=b.bounding_radius,
                length=float(-(b.berry_positions[:, 2] - b.berry_radii).min()),
                torn=torn is not None and b.index in torn,
            )
        )
    c = spec.container
    return GroundTruth(
        time=float(data.time),
        bunches=tuple(bunches),
        target=spec.target,
        container_center=c.center.copy(),
        container_inner_half=c.inner_half.copy(),
        container_floor=c.floor_height,
        container_top=c.top_height,
        scenario=spec.scenario.value,
        seed=spec.seed,
    )
