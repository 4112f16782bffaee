"""VineyardSim API: determinism, frames with intrinsics and pose, validation, ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.robot.farming_robot import JOINT_NAMES
from vendemmia.world.simulation import (
    CAMERAS,
    SEG_BUNCH,
    SEG_PEDUNCLE,
    VineyardSim,
    command,
)
from vendemmia.world.state import RobotCommand


def _run(sim: VineyardSim, steps: int = 200):
    v = np.zeros(len(JOINT_NAMES))
    v[JOINT_NAMES.index("right_arm_2")] = 0.2
    v[JOINT_NAMES.index("head_pan")] = -0.3
    state = None
    for _ in range(steps):
        state = sim.step(command(v, grippers={"right": True}))
    return state


def test_same_seed_identical_states_and_images() -> None:
    a = VineyardSim(scenario="multi", seed=5)
    b = VineyardSim(scenario="multi", seed=5)
    sa, sb = _run(a), _run(b)
    assert sa.time == sb.time
    assert np.array_equal(sa.q, sb.q) and np.array_equal(sa.qdot, sb.qdot)
    for arm in ("left", "right"):
        assert np.array_equal(sa.wrist[arm].force, sb.wrist[arm].force)
        assert np.array_equal(sa.wrist[arm].torque, sb.wrist[arm].torque)
    fa, fb = a.render("head_camera", 320, 240), b.render("head_camera", 320, 240)
    assert np.array_equal(fa.rgb, fb.rgb) and np.array_equal(fa.depth, fb.depth)
    assert np.array_equal(fa.camera_to_world, fb.camera_to_world)
    # reset reproduces the same world too
    a.reset("multi", 5)
    assert np.array_equal(_run(a).q, sa.q)


def test_different_seeds_give_different_scenes() -> None:
    a = VineyardSim(scenario="visible", seed=1)
    b = VineyardSim(scenario="visible", seed=2)
    fa, fb = a.render("head_camera", 160, 120), b.render("head_camera", 160, 120)
    assert not np.array_equal(fa.rgb, fb.rgb)
    ta, tb = a.ground_truth(), b.ground_truth()
    assert not np.allclose(ta.target_bunch.cut_point, tb.target_bunch.cut_point)


def test_frame_defaults_intrinsics_and_pose() -> None:
    sim = VineyardSim(scenario="visible", seed=0)
    frame = sim.render("head_camera")
    assert frame.rgb.shape == (480, 640, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == (480, 640) and frame.depth.dtype == np.float32
    k = frame.intrinsics
    assert (k.width, k.height) == (640, 480)
    assert k.fy == pytest.approx(240 / np.tan(np.radians(42.5 / 2)))
    assert k.fx == k.fy and k.cx == pytest.approx(319.5) and k.cy == pytest.approx(239.5)
    # Optical frame: z along the camera's viewing direction (the head body's +x).
    pose = frame.camera_to_world
    head = sim.data.site("head_camera")
    assert np.allclose(pose[:3, 3], sim.data.cam("head_camera").xpos)
    assert pose[:3, 2] @ head.xmat.reshape(3, 3)[:, 0] > 0.999
    assert pose[:3, 1] @ np.array([0.0, 0.0, 1.0]) < 0.0  # image y points down-ish
    for cam in CAMERAS:
        f = sim.render(cam, 160, 120, noise=False)
        assert f.name == cam and f.intrinsics.width == 160


def test_depth_back_projects_onto_the_bunch() -> None:
    sim = VineyardSim(scenario="visible", seed=0)
    frame = sim.render("head_camera", 320, 240, noise=False)
    seg = sim.render_segmentation("head_camera", 320, 240)
    target = sim.ground_truth().target_bunch
    mask = seg.mask(SEG_BUNCH, target.index)
    assert mask.sum() > 100
    points = frame.points_world(mask)
    # Berry surfaces lie within the bunch's extent around its axis.
    radial = np.linalg.norm(points[:, :2] - target.position[:2], axis=1)
    assert np.median(radial) < target.bounding_radius + 0.01
    # And the projected cut point falls on the peduncle's pixels (±3 px).
    u, v = frame.world_to_pixel(target.cut_point[None, :])[0]
    ped = seg.mask(SEG_PEDUNCLE, target.index)
    vv, uu = np.nonzero(ped)
    assert np.min(np.hypot(uu - u, vv - v)) < 3.0


def test_ground_truth_contents() -> None:
    sim = VineyardSim(scenario="multi", seed=0)
    gt = sim.ground_truth()
    assert len(gt.bunches) == len(sim.spec.bunches)
    for b in gt.bunches:
        assert b.attached and b.held_by is None and not b.harvested
        assert b.peduncle.shape == (4, 3)
        assert np.linalg.norm(b.cut_point - b.attach_point) == pytest.approx(0.015, abs=1e-6)
        assert 0.15 <= b.mass <= 0.6
    # Bunches at rest hang where the spec put them.
    _run(sim, 300)
    for b, spec in zip(sim.ground_truth().bunches, sim.spec.bunches, strict=True):
        assert np.linalg.norm(b.attach_point - spec.attach) < 0.003


def test_validation_errors_name_the_field() -> None:
    sim = VineyardSim(scenario="visible", seed=0)
    with pytest.raises(InputError, match="joint_velocities"):
        RobotCommand(np.zeros(5))
    with pytest.raises(InputError, match="joint_velocities"):
        RobotCommand(np.full(21, np.nan))
    with pytest.raises(InputError, match="gripper_closed"):
        RobotCommand(np.zeros(21), gripper_closed={"middle": True})
    with pytest.raises(InputError, match="command"):
        sim.step("go")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="camera"):
        sim.render("tail_camera")
    with pytest.raises(InputError, match="width"):
        sim.render("head_camera", 0, 10)
    with pytest.raises(InputError, match="scenario"):
        sim.reset("cloudy", 0)
    with pytest.raises(InputError, match="q"):
        sim.set_joint_positions(np.zeros(3))


def test_commands_are_immutable_and_share_the_open_flags() -> None:
    from vendemmia.world.state import ALL_OPEN

    plain = RobotCommand(np.zeros(21))
    assert plain.gripper_closed is ALL_OPEN and RobotCommand().scissors_closed is ALL_OPEN
    assert RobotCommand(np.zeros(21), gripper_closed={}).gripper_closed is ALL_OPEN
    closing = RobotCommand(np.zeros(21), gripper_closed={"left": True})
    assert dict(closing.gripper_closed) == {"left": True, "right": False}
    with pytest.raises(AttributeError, match="immutable"):
        plain.joint_velocities = np.ones(21)  # type: ignore[misc]
    with pytest.raises(TypeError):
        closing.gripper_closed["right"] = True  # type: ignore[index]
    # A command with a huge (finite) velocity is accepted (the actuators clip it); one with
    # an infinity anywhere is not.
    RobotCommand(np.full(21, 1e200))
    v = np.zeros(21)
    v[20] = np.inf
    with pytest.raises(InputError, match="joint_velocities"):
        RobotCommand(v)
    strided = np.zeros(42)[::2]  # not contiguous: checked all the same
    strided[3] = np.nan
    with pytest.raises(InputError, match="joint_velocities"):
        RobotCommand(strided)


def test_diverging_physics_raises_simulation_error() -> None:
    from vendemmia.errors import SimulationError

    sim = VineyardSim(scenario="visible", seed=0)
    sim.data.qvel[:] = np.nan
    with pytest.raises(SimulationError, match="t ="):
        sim.step(command())
