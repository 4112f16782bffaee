"""SceneSpec → a complete MJCF model of the vineyard row with the farming robot.

Names in the model (used by the simulation, the ground truth and segmentation):

- ``bunch{i}`` free body (origin at the top of the rachis), geoms ``bunch{i}_berry{k}`` and
  ``bunch{i}_rachis``; its peduncle is the chain of bodies ``bunch{i}_ped2`` (lowest, on the
  bunch), ``bunch{i}_ped1``, ``bunch{i}_ped0`` (top, at the cane), geoms ``bunch{i}_ped{j}``,
  joined by ball joints; site ``bunch{i}_attach`` at the top end of ``ped0``;
- equality ``bunch{i}_stem`` (``connect``: ped0's top end to the world, where the cane is);
  the cut deactivates it;
- equalities ``{arm}_grasp_bunch{i}_ped{j}`` and ``{arm}_grasp_bunch{i}`` (``weld``: the
  gripper to a peduncle segment or to the bunch body), inactive until a grasp succeeds;
- ``leaf{k}``, ``cane{k}``, ``post{k}``, ``wire{k}``, ``crate_*``, ``stand``, ``ground``.

Geom groups: 0 ground, structures, canes and wires, 1 collision proxies (never rendered),
2 robot, 3 leaves, 4 bunches (berries and rachis), 5 peduncles. Collisions (the contact bits
of ``robot/farming_robot.py``): each bunch collides through one invisible capsule
``bunch{i}_proxy`` (``COLLIDE_BUNCH``, on the joint-less child body ``bunch{i}_hull``) with
the ground, the posts and the crate (``COLLIDE_STRUCTURE``) and the robot, not with other
bunches; its contacts have rolling and torsional friction (condim 6) and the solver's
no-slip pass removes the creep of soft friction, so a dropped bunch stops (and falls asleep)
instead of rolling or spinning away. Canes and wires (``COLLIDE_PLANT``) touch only the robot; a
cane's contact is soft (``CANE_SOLREF``, ``CANE_SOLIMP``: a green shoot gives way a few
centimetres under an arm and pushes back), a wire's is stiff. Berries are visual only (they
carry the mass); leaves and peduncles never collide (an arm brushes through foliage; the jaws
close around a stem, the grasp and cut rules decide what they hold). Of the robot's sensors
the world model keeps the wrist force/torque pairs (joint states are read from
``qpos``/``qvel``).

Sleeping is enabled: a bunch hanging at rest is put to sleep by MuJoCo (it then costs nothing
to simulate); the simulation wakes it whenever it is grasped, cut or released.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from vendemmia.robot.farming_robot import (
    ARMS,
    COLLIDE_BUNCH,
    COLLIDE_PLANT,
    COLLIDE_STRUCTURE,
    farming_robot_mjcf,
)
from vendemmia.world.look import SceneLook
from vendemmia.world.look_mjcf import (
    assets,
    bunch_look_xml,
    ground_asset,
    ground_half_size,
    row_xml,
)
from vendemmia.world.scenario import BunchSpec, SceneSpec

GROUP_STRUCTURE = 0
GROUP_CANE = 0
GROUP_PROXY = 1
GROUP_ROBOT = 2
GROUP_LEAF = 3
GROUP_BUNCH = 4
GROUP_PEDUNCLE = 5

PEDUNCLE_SEGMENTS = 3
PEDUNCLE_STIFFNESS = 0.05  # N·m/rad per ball joint
PEDUNCLE_DAMPING = 0.01  # N·m·s/rad per ball joint
RACHIS_MASS_FRACTION = 0.03
RACHIS_LENGTH_FRACTION = 0.85  # the rachis' capsule spans this share of the rachis length
# A bunch's contacts: sliding, torsional (m) and rolling (m) friction.
BUNCH_FRICTION = "0.8 0.02 0.01"
# A cane's contact: soft (time constant 50 ms, impedance falling to 0.2 at 3 cm), a shoot
# bending away from an arm.
CANE_SOLREF = "0.05 1"
CANE_SOLIMP = "0.2 0.9 0.03"
SHADOW_SIZE = 1024  # texels of the sun's shadow map (with the look)
_STRUCTURE = f'contype="{COLLIDE_STRUCTURE}" conaffinity="{COLLIDE_BUNCH}"'


def _v(x: np.ndarray | tuple[float, ...] | list[float]) -> str:
    return " ".join(f"{float(c):.6g}" for c in x)


def _rgba(rgb: np.ndarray, alpha: float = 1.0) -> str:
    return _v([*np.clip(rgb, 0.0, 1.0), alpha])


def _yaw_quat(yaw: float) -> str:
    return _v([math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)])


def _bunch_xml(b: BunchSpec, look: SceneLook | None = None) -> str:
    """The bunch's free body with its peduncle chain as children, pointing up to the cane.
    With a ``look``, the physical berries (which carry the mass) are never drawn and the
    look's berries and stalks (mass 0, no contact) are drawn instead."""
    seg = b.peduncle_length / PEDUNCLE_SEGMENTS
    berry_mass = (1.0 - RACHIS_MASS_FRACTION) * b.mass / len(b.berry_radii)
    n = b.name
    rachis_end = -RACHIS_LENGTH_FRACTION * b.rachis_length
    lines = [
        f'<body name="{n}" pos="{_v(b.top)}" quat="{_yaw_quat(b.yaw)}">',
        f'  <freejoint name="{n}_free"/>',
        f'  <geom name="{n}_rachis" type="capsule" fromto="0 0 0 0 0 {rachis_end:.5f}"'
        f' size="0.0035" mass="{RACHIS_MASS_FRACTION * b.mass:.6g}" group="{GROUP_BUNCH}"'
        f' rgba="{_rgba(b.peduncle_color * 0.9)}" contype="0" conaffinity="0"/>',
    ]
    berry_group = GROUP_BUNCH if look is None else GROUP_PROXY
    for k, (p, r, c) in enumerate(zip(b.berry_positions, b.berry_radii, b.berry_colors,
                                      strict=True)):
        lines.append(
            f'  <geom name="{n}_berry{k}" type="sphere" pos="{_v(p)}" size="{r:.5f}"'
            f' mass="{berry_mass:.6g}" rgba="{_rgba(c)}" group="{berry_group}" contype="0"'
            f' conaffinity="0"/>'
        )
    if look is not None:
        lines.extend(bunch_look_xml(b, look))
    extent = np.linalg.norm(b.berry_positions[:, :2], axis=1) + b.berry_radii
    proxy_r = float(np.clip(0.8 * np.median(extent), 0.02, 0.08))
    z_top = float(np.max(b.berry_positions[:, 2])) - proxy_r * 0.5
    z_bot = float(np.min(b.berry_positions[:, 2] - b.berry_radii)) + proxy_r
    z_bot = min(z_bot, z_top - 0.01)
    # The proxy sits on a joint-less child body (rigidly fixed to the bunch): the broad phase's
    # cost grows with every geom of a colliding body, berries included although they do not
    # collide; measured, this saves ≈ 1.5 µs per bunch and physics step.
    lines.append(
        f'  <body name="{n}_hull"><geom name="{n}_proxy" type="capsule"'
        f' fromto="0 0 {z_top:.5f} 0 0 {z_bot:.5f}" size="{proxy_r:.5f}" mass="0"'
        f' group="{GROUP_PROXY}" contype="{COLLIDE_BUNCH}" conaffinity="{COLLIDE_STRUCTURE}"'
        f' condim="6" friction="{BUNCH_FRICTION}" rgba="0.5 0.5 0.5 0.3"/></body>'
    )
    # Peduncle chain: ped2 sits on the bunch, ped0 reaches the cane.
    depth = ""
    close = []
    seg_mass = b.peduncle_mass / PEDUNCLE_SEGMENTS
    for j in (2, 1, 0):
        pos = "0 0 0" if j == 2 else f"0 0 {seg:.6g}"
        depth += "  "
        lines.append(f'{depth}<body name="{n}_ped{j}" pos="{pos}">')
        lines.append(
            f'{depth}  <joint name="{n}_ped{j}_ball" type="ball" stiffness="{PEDUNCLE_STIFFNESS}"'
            f' damping="{PEDUNCLE_DAMPING}" armature="0.0002"/>'
        )
        lines.append(
            f'{depth}  <geom name="{n}_ped{j}" type="capsule" fromto="0 0 0 0 0 {seg:.6g}"'
            f' size="{b.peduncle_radius:.5f}" mass="{seg_mass:.6g}" group="{GROUP_PEDUNCLE}"'
            f' rgba="{_rgba(b.peduncle_color)}" contype="0" conaffinity="0"/>'
        )
        if j == 0:
            lines.append(f'{depth}  <site name="{n}_attach" pos="0 0 {seg:.6g}" size="0.004"'
                         f' group="5"/>')
        close.append(f"{depth}</body>")
    lines.extend(reversed(close))
    lines.append("</body>")
    return "\n      ".join(lines)


def _crate_xml(spec: SceneSpec) -> str:
    c = spec.container
    cx, cy = c.center
    hx, hy = c.inner_half
    t = c.wall_thickness
    h = c.wall_height
    f = c.floor_height
    rgba = _rgba(c.color)
    attrs = (f'{_STRUCTURE} group="{GROUP_STRUCTURE}" rgba="{rgba}"'
             ' friction="1 0.01 0.001"')
    parts = [
        f'<geom name="stand" type="box" pos="{cx:.4f} {cy:.4f} {(f - t) / 2:.4f}"'
        f' size="{hx + t:.4f} {hy + t:.4f} {(f - t) / 2:.4f}" {_STRUCTURE}'
        f' group="{GROUP_STRUCTURE}" rgba="0.35 0.3 0.25 1"/>',
        f'<geom name="crate_floor" type="box" pos="{cx:.4f} {cy:.4f} {f - t / 2:.4f}"'
        f' size="{hx + t:.4f} {hy + t:.4f} {t / 2:.4f}" {attrs}/>',
        f'<geom name="crate_wall_px" type="box" pos="{cx + hx + t / 2:.4f} {cy:.4f}'
        f' {f + h / 2:.4f}\"'
        f' size="{t / 2:.4f} {hy + t:.4f} {h / 2:.4f}" {attrs}/>',
        f'<geom name="crate_wall_nx" type="box" pos="{cx - hx - t / 2:.4f} {cy:.4f}'
        f' {f + h / 2:.4f}\"'
        f' size="{t / 2:.4f} {hy + t:.4f} {h / 2:.4f}" {attrs}/>',
        f'<geom name="crate_wall_py" type="box" pos="{cx:.4f} {cy + hy + t / 2:.4f}'
        f' {f + h / 2:.4f}\"'
        f' size="{hx:.4f} {t / 2:.4f} {h / 2:.4f}" {attrs}/>',
        f'<geom name="crate_wall_ny" type="box" pos="{cx:.4f} {cy - hy - t / 2:.4f}'
        f' {f + h / 2:.4f}\"'
        f' size="{hx:.4f} {t / 2:.4f} {h / 2:.4f}" {attrs}/>',
    ]
    return "\n    ".join(parts)


def _static(name: str, geoms: str) -> str:
    """``geoms`` on a static body of their own (no joint: fixed in the world). The collision
    broad phase bounds each body by a box: the world body's box spans the whole row, so
    every robot link would be tested against all its geoms on every step; a post, wire,
    cane or the crate on its own body is tested only when a link comes near it."""
    return f'<body name="{name}">{geoms}</body>'


def _world_sensors(sensors: str) -> str:
    """The robot's sensors the world reads: the wrist force/torque pairs only.

    The world reads joint positions and velocities straight from ``qpos``/``qvel`` (exact, as
    the robot's ``jointpos``/``jointvel`` sensors would give them); leaving those 42 sensors
    out saves ≈ 4 µs per physics step.
    """
    keep = [line.strip() for line in sensors.splitlines()
            if line.strip().startswith(("<force ", "<torque "))]
    return "\n    ".join(keep)


def scene_xml(spec: SceneSpec, offscreen: tuple[int, int] = (640, 480)) -> str:
    """The full MJCF of ``spec`` with the robot; ``offscreen`` is the largest render size.
    A scene with a look names files: compile it with :func:`scene_model`."""
    return scene_xml_and_assets(spec, offscreen)[0]


def scene_model(spec: SceneSpec, offscreen: tuple[int, int] = (640, 480)) -> mujoco.MjModel:
    """The compiled model of ``spec`` (its look's meshes and textures as in-memory files)."""
    xml, files = scene_xml_and_assets(spec, offscreen)
    return mujoco.MjModel.from_xml_string(xml, files)


def scene_xml_and_assets(spec: SceneSpec, offscreen: tuple[int, int] = (640, 480)
                         ) -> tuple[str, dict[str, bytes]]:
    """The full MJCF of ``spec`` and the files it names (bytes by name)."""
    robot = farming_robot_mjcf()
    look_assets, files, look_leaves = assets(spec)
    light = spec.lighting
    world: list[str] = []
    half = ground_half_size(spec)
    world.append(
        f'<geom name="ground" type="plane" size="{half:g} {half:g} 0.1"'
        f' material="ground" {_STRUCTURE}'
        f' group="{GROUP_STRUCTURE}" friction="1 0.01 0.001"/>'
    )
    # With the look, the sun casts shadows (centred on the fruit zone) and a highlight.
    shadow = "true" if spec.look is not None else "false"
    sun_pos = "0.7 0 1.4" if spec.look is not None else "0 0 5"
    sun_specular = 0.3 if spec.look is not None else 0.05
    world.append(
        f'<light name="sun" directional="true" castshadow="{shadow}" pos="{sun_pos}"'
        f' dir="{_v(light.sun_direction)}" diffuse="{_v([light.sun_diffuse] * 3)}"'
        f' specular="{_v([sun_specular] * 3)}" ambient="{_v([light.ambient] * 3)}"/>'
    )
    for k, post in enumerate(spec.posts):
        world.append(_static(f"post{k}",
            f'<geom name="post{k}" type="cylinder" pos="{post.position[0]:.4f}'
            f' {post.position[1]:.4f} {post.height / 2:.4f}" size="{post.radius:.4f}'
            f' {post.height / 2:.4f}" rgba="0.45 0.33 0.2 1" {_STRUCTURE}'
            f' group="{GROUP_STRUCTURE}"/>'
        ))
    for k, (a, b, r) in enumerate(spec.wires):
        world.append(_static(f"wire{k}",
            f'<geom name="wire{k}" type="capsule" fromto="{_v(a)} {_v(b)}" size="{r:.4f}"'
            f' rgba="0.6 0.6 0.62 1" contype="{COLLIDE_PLANT}" conaffinity="0"'
            f' group="{GROUP_CANE}"/>'
        ))
    for k, cane in enumerate(spec.canes):
        world.append(_static(f"cane{k}",
            f'<geom name="cane{k}" type="capsule" fromto="{_v(cane.start)} {_v(cane.end)}"'
            f' size="{cane.radius:.4f}" rgba="{_rgba(cane.color)}" contype="{COLLIDE_PLANT}"'
            f' conaffinity="0" solref="{CANE_SOLREF}" solimp="{CANE_SOLIMP}"'
            f' group="{GROUP_CANE}"/>'
        ))
    # The leaves on a static body of their own too: on the world body (with the ground) the
    # collision pipeline would go through them on every step although they never collide.
    world.append(_static("foliage", look_leaves if spec.look is not None else "".join(
        f'<geom name="leaf{k}" type="ellipsoid" pos="{_v(leaf.center)}"'
        f' quat="{_v(leaf.quat)}" size="{_v(leaf.radii)}" rgba="{_rgba(leaf.color)}"'
        f' contype="0" conaffinity="0" group="{GROUP_LEAF}"/>'
        for k, leaf in enumerate(spec.leaves))))
    if spec.look is not None:
        world.extend(row_xml(spec))
    world.append(_static("crate", _crate_xml(spec)))
    world.append(robot.body)
    for b in spec.bunches:
        world.append(_bunch_xml(b, spec.look))

    equalities = []
    for b in spec.bunches:
        seg = b.peduncle_length / PEDUNCLE_SEGMENTS
        equalities.append(
            f'<connect name="{b.name}_stem" body1="{b.name}_ped0" body2="world"'
            f' anchor="0 0 {seg:.6g}" solref="0.004 1"/>'
        )
        for arm in ARMS:
            for j in range(PEDUNCLE_SEGMENTS):
                equalities.append(
                    f'<weld name="{arm}_grasp_{b.name}_ped{j}" body1="{arm}_gripper"'
                    f' body2="{b.name}_ped{j}" active="false" solref="0.004 1"/>'
                )
            equalities.append(
                f'<weld name="{arm}_grasp_{b.name}" body1="{arm}_gripper" body2="{b.name}"'
                f' active="false" solref="0.004 1"/>'
            )

    w, h = offscreen
    sky_top, sky_bottom = sky_colours(spec)
    return f"""<mujoco model="vineyard_{spec.scenario.value}_{spec.seed}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="pyramidal" solver="PGS"
          noslip_iterations="3">
    <flag sleep="enable" autoreset="disable"/>
  </option>
  <size memory="64M"/>
  <statistic extent="2.0" center="0.5 0 1.0"/>
  <visual>
    <global offwidth="{w}" offheight="{h}"/>
    <quality offsamples="0" numslices="12" numstacks="6"
             shadowsize="{SHADOW_SIZE if spec.look is not None else 0}"/>
    <map znear="0.005" zfar="10"/>
    <headlight ambient="0 0 0" diffuse="{_v([light.headlight] * 3)}" specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="{_v(sky_top)}"
             rgb2="{_v(sky_bottom)}" width="64" height="64"/>
    {ground_asset(spec)}
    {look_assets}
  </asset>
  <default>{robot.defaults}</default>
  <worldbody>
    {chr(10).join("    " + line for line in world)}
  </worldbody>
  <actuator>{robot.actuators}</actuator>
  <sensor>{_world_sensors(robot.sensors)}</sensor>
  <equality>
    {chr(10).join("    " + e for e in equalities)}
  </equality>
</mujoco>""", files


def camera_settings(spec: SceneSpec, shadows: bool = False) -> dict[str, object]:
    """``CameraRenderer``'s settings for the model of ``spec``: its sky painted, its ground
    plane painted, its look's exposure, the sun's shadows (with a look and ``shadows``)."""
    look = spec.look
    return {"sky": sky_colours(spec), "ground": "ground",
            "exposure": None if look is None else look.exposure,
            "shadows": bool(shadows) and look is not None}


def sky_colours(spec: SceneSpec) -> tuple[np.ndarray, np.ndarray]:
    """(top, bottom) RGB of the scene's sky gradient (its look's if it has one)."""
    if spec.look is not None:
        return spec.look.sky_top, spec.look.sky_bottom
    return spec.lighting.sky_top, spec.lighting.sky_bottom
