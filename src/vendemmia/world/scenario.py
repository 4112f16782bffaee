"""Scene generation: a row of table grapes in front of the robot, from a scenario and a seed.

What a scene is made of (``SceneSpec`` and its parts, the scenarios) is in
``world/scene_spec.py``, re-exported here.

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
from dataclasses import replace

import numpy as np

from vendemmia.errors import InputError
from vendemmia.geometry import point_segment_distance
from vendemmia.validation import FloatArray
from vendemmia.world.scene_parts import (
    _VARIETIES,
    _cane_color,
    _ClearZones,
    _leaf_color,
    _leaf_cup,
    _leaf_rotation,
    _make_bunch,
    _occluder,
    _quat_from_matrix,
    _shoot_for,
    _side_view_dir,
    _toward_robot,
)
from vendemmia.world.scene_spec import (
    CASE_OCCLUDED,
    CASE_VISIBLE,
    CASE_WRIST,
    CORDON_HEIGHT,
    CUT_BELOW_CANE,
    HEAD_CAMERA_OFFSET,
    HEAD_TILT_AXIS,
    SCENARIO_NAMES,
    UPPER_WIRE_HEIGHT,
    WRIST_VIEW_DISTANCE,
    BunchSpec,
    CaneSpec,
    ContainerSpec,
    LeafSpec,
    LightingSpec,
    PostSpec,
    Scenario,
    SceneSpec,
)

__all__ = [
    "CASE_OCCLUDED",
    "CASE_VISIBLE",
    "CASE_WRIST",
    "CORDON_HEIGHT",
    "CUT_BELOW_CANE",
    "HEAD_CAMERA_OFFSET",
    "HEAD_TILT_AXIS",
    "SCENARIO_NAMES",
    "UPPER_WIRE_HEIGHT",
    "WRIST_VIEW_DISTANCE",
    "BunchSpec",
    "CaneSpec",
    "ContainerSpec",
    "LeafSpec",
    "LightingSpec",
    "PostSpec",
    "Scenario",
    "SceneSpec",
    "generate_scene",
    "head_eye_estimate",
    "scenario_rng",
]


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
                point_segment_distance(b.center, eye, o.peduncle_center) < b.bounding_radius + 0.01
                or point_segment_distance(b.top, eye, o.attach) < b.bounding_radius + 0.01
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
