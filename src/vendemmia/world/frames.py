"""Head-camera frames of a few scenes as pictures (RGB, and depth colour-mapped), for a reader.

:func:`write_frames` builds each scene, puts both arms in a given posture (the harvest's
observation posture, from the caller) and turns the head to the target bunch's peduncle, then
writes the RGB image and the noisy depth (near = dark red through yellow to far = blue-violet,
no reading = black) as PNG files.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from vendemmia.errors import InputError
from vendemmia.robot.farming_robot import JOINT_NAMES, arm_joint_names
from vendemmia.world.simulation import VineyardSim, WorldConfig
from vendemmia.world.textures import png_bytes

# (scenario, seed): both varieties' colours, one and several bunches, hidden peduncles.
DEFAULT_SHOTS: tuple[tuple[str, int], ...] = (
    ("visible", 0), ("visible", 5), ("wrist", 2), ("occluded", 1), ("multi", 1),
)
DEPTH_RANGE = (0.3, 3.0)  # m, the colour map's span


def depth_colours(depth: NDArray[np.floating], near: float = DEPTH_RANGE[0],
                  far: float = DEPTH_RANGE[1]) -> NDArray[np.uint8]:
    """(H, W, 3) uint8 picture of a metric depth image (m, 0 = no reading: black)."""
    z = np.asarray(depth, dtype=np.float64)
    t = np.clip((z - near) / (far - near), 0.0, 1.0)
    # A perceptual-ish ramp: dark red → orange → yellow → green-cyan → blue → violet.
    stops = np.array([[0.50, 0.0, 0.05], [0.95, 0.35, 0.05], [0.98, 0.85, 0.2],
                      [0.3, 0.8, 0.55], [0.15, 0.45, 0.9], [0.35, 0.15, 0.55]])
    x = t * (len(stops) - 1)
    k = np.minimum(x.astype(int), len(stops) - 2)
    f = (x - k)[..., None]
    rgb = stops[k] * (1.0 - f) + stops[k + 1] * f
    rgb[z <= 0.0] = 0.0
    return (255.0 * rgb + 0.5).astype(np.uint8)


def head_on(sim: VineyardSim, arm_posture: Mapping[str, Sequence[float]],
            target: NDArray[np.floating]) -> NDArray[np.float64]:
    """The robot's joint positions (21,) at its nominal posture with each arm of
    ``arm_posture`` (7 joint values, rad) set, the head turned to look at ``target`` (world,
    m) from the head's tilt axis."""
    q = np.array(sim.state().q, dtype=float)
    for arm, values in arm_posture.items():
        names = arm_joint_names(arm)
        if len(values) != len(names):
            raise InputError("arm_posture", f"{arm}: expected {len(names)} values")
        q[[JOINT_NAMES.index(n) for n in names]] = values
    axis = np.array(sim.data.xpos[sim.model.body("head_tilt_link").id])
    d = np.asarray(target, dtype=float) - axis
    q[JOINT_NAMES.index("head_pan")] = math.atan2(d[1], d[0])
    q[JOINT_NAMES.index("head_tilt")] = math.atan2(-d[2], math.hypot(d[0], d[1]))
    return q


def write_frames(out: Path | str, arm_posture: Mapping[str, Sequence[float]],
                 shots: Sequence[tuple[str, int]] = DEFAULT_SHOTS, width: int = 640,
                 height: int = 480, config: WorldConfig | None = None) -> list[Path]:
    """Write ``{scenario}-{seed}-rgb.png`` and ``-depth.png`` per shot into ``out``; returns
    the files written. ``config``: the world's (default: :meth:`WorldConfig.vineyard`)."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for scenario, seed in shots:
        with VineyardSim(config or WorldConfig.vineyard(), scenario=scenario, seed=seed) as sim:
            target = sim.spec.bunches[sim.spec.target]
            sim.reset(scenario, seed, q0=head_on(sim, arm_posture, target.peduncle_center))
            frame = sim.render("head_camera", width, height)
            for kind, image in (("rgb", frame.rgb), ("depth", depth_colours(frame.depth))):
                path = folder / f"{scenario}-{seed}-{kind}.png"
                path.write_bytes(png_bytes(image))
                written.append(path)
    return written
