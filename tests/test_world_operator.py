"""The simulated operator guides the tool to the cut pose of the bunch it is asked about.

The robot is driven by a plain hand-guiding controller written here, not by the package's:
an admittance with the paper's mass and damping (K_M = 20 kg and 3 kg·m², K_D = 253 N·s/m and
27 N·m·s/rad), v = (K_M/Ts · v_prev + w_ext) / (K_M/Ts + K_D) for the twist at the TCP,
mapped to the arm's joints by damped least squares, q̇ = J⁺ v, with the external wrench w_ext
from the wrist reading with the gripper's weight removed, moved to the TCP. (Pure damping,
v = f_ext / K_D, is unstable at Ts = 2 ms: the gripper's own 0.8 kg inertia enters the reading
with a loop gain m / (K_D Ts) ≈ 1.6.)
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vendemmia.geometry import rotation_log
from vendemmia.robot.farming_robot import BLADE_OFFSET, GRIP_DEPTH, JOINT_NAMES, arm_joint_names
from vendemmia.world.grip_point import grip_pose
from vendemmia.world.operator import (
    GUIDING,
    RELEASED,
    RETRY_TURNS,
    OperatorConfig,
    minimum_jerk,
)
from vendemmia.world.reach import tool_pose
from vendemmia.world.simulation import VineyardSim, WorldConfig, command
from vendemmia.world.state import CUT_OK, GRASP_OK, OPERATOR
from vendemmia.world.wrist_sensor import gripper_weight_wrench

ARM = "right"
K_M = np.array([20.0, 20.0, 20.0, 3.0, 3.0, 3.0])
K_D = np.array([253.0, 253.0, 253.0, 27.0, 27.0, 27.0])


class HandGuiding:
    """Hand-guiding admittance on the arm's joints (see module docstring)."""

    def __init__(self, sim: VineyardSim) -> None:
        self.sim = sim
        m = sim.model
        self.cols = [JOINT_NAMES.index(j) for j in arm_joint_names(ARM)]
        self.dofs = m.jnt_dofadr[[m.joint(j).id for j in arm_joint_names(ARM)]]
        self.site = m.site(f"{ARM}_tcp").id
        self.jp = np.zeros((3, m.nv))
        self.jr = np.zeros((3, m.nv))
        self.v = np.zeros(6)

    def __call__(self, state):
        m, d = self.sim.model, self.sim.data
        reading = state.wrist[ARM]
        rot = reading.sensor_to_world[:3, :3]
        weight, weight_torque = gripper_weight_wrench(m, d, ARM)
        f_ext = -(rot @ reading.force - weight)
        t_ext = -(rot @ reading.torque - weight_torque)  # about the sensor
        lever = d.site_xpos[self.site] - reading.sensor_to_world[:3, 3]
        t_ext = t_ext - np.cross(lever, f_ext)  # about the TCP
        if np.linalg.norm(f_ext) < 1.5:  # dead bands against sensor noise
            f_ext = np.zeros(3)
        if np.linalg.norm(t_ext) < 0.1:
            t_ext = np.zeros(3)
        ts = self.sim.dt
        self.v = (K_M / ts * self.v + np.concatenate([f_ext, t_ext])) / (K_M / ts + K_D)
        mujoco.mj_jacSite(m, d, self.jp, self.jr, self.site)
        jac = np.vstack([self.jp[:, self.dofs], self.jr[:, self.dofs]])
        dq = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), self.v)
        qdot = np.zeros(len(JOINT_NAMES))
        qdot[self.cols] = dq
        return command(qdot)


def _true_cut_pose(sim: VineyardSim, index: int) -> tuple[np.ndarray, np.ndarray]:
    """Where the operator aims: the grip a person chooses on the true peduncle."""
    truth = sim.ground_truth().bunches[index]
    return grip_pose(np.asarray(truth.peduncle), sim.data.body("torso").xpos,
                     sim.config.operator.grip_drop)


def test_minimum_jerk_endpoints() -> None:
    a, b = np.zeros(3), np.array([1.0, 2.0, 3.0])
    p0, v0 = minimum_jerk(a, b, 2.0, 0.0)
    p1, v1 = minimum_jerk(a, b, 2.0, 2.0)
    pm, vm = minimum_jerk(a, b, 2.0, 1.0)
    np.testing.assert_allclose(p0, a)
    np.testing.assert_allclose(p1, b)
    np.testing.assert_allclose(pm, 0.5 * b)
    assert np.linalg.norm(v0) == 0.0 and np.linalg.norm(v1) == 0.0
    np.testing.assert_allclose(vm, 1.875 * b / 2.0)


def test_operator_guides_to_the_bunch_asked_about_and_the_harvest_succeeds() -> None:
    # Two bunches within reach, 12 cm apart: the robot asks about the farther one.
    # (A quick operator, pushing harder soon when a cane holds the tool back; it grips at the
    # cut point: the plain controller here moves the arm's joints only, and the lower grip
    # there takes the torso's turn too.)
    config = WorldConfig(operator=OperatorConfig(reaction_delay=0.5, persistence=3.0,
                                                 grip_drop=0.0))
    sim = VineyardSim(config, "multi", 3)
    tcp = sim.data.site(f"{ARM}_tcp").xpos.copy()
    asked, other = 2, 1
    goal_asked, _ = _true_cut_pose(sim, asked)
    goal_other, _ = _true_cut_pose(sim, other)
    assert np.linalg.norm(goal_other - tcp) < np.linalg.norm(goal_asked - tcp)
    assert np.linalg.norm(goal_other - goal_asked) > 0.1
    controller = HandGuiding(sim)
    state = sim.state()
    assert sim.request_help(ARM, asked)
    seen_guiding = False
    path = []
    for _ in range(int(25.0 / sim.dt)):
        state = sim.step(controller(state))
        seen_guiding |= sim.operator.status.state == GUIDING
        path.append(sim.data.site(f"{ARM}_tcp").xpos.copy())
        if sim.operator.status.state == RELEASED:
            break
    status = sim.operator.status
    assert seen_guiding and status.state == RELEASED, f"operator {status.state}"
    # It brought the tool in front of the stem first, then onto it along the approach.
    goal, goal_rotation = _true_cut_pose(sim, asked)
    waypoint = goal - config.operator.approach_distance * goal_rotation[:, 0]
    assert np.min(np.linalg.norm(np.array(path) - waypoint, axis=1)) < 0.04  # (it lags the hand)
    assert status.bunch == asked
    assert status.final_error <= config.operator.tolerance
    assert status.final_angle_error <= config.operator.angle_tolerance
    assert status.effort > 0.0 and 0.0 < status.peak_force <= 40.0 + 1e-9
    # Let go: nothing applied any more, the robot coasts to a stop near the cut pose.
    for _ in range(100):
        state = sim.step(controller(state))
    assert np.abs(sim.data.xfrc_applied).max() < 1e-6
    position, rotation = _true_cut_pose(sim, asked)
    site = sim.data.site(f"{ARM}_tcp")
    # (it may have come from another side, turned about the stem: the TCP then lies on a
    # circle of radius GRIP_DEPTH around the stem, the tool turned as much)
    assert np.linalg.norm(site.xpos - position) <= 0.015 + GRIP_DEPTH * max(RETRY_TURNS)
    angle = np.linalg.norm(rotation_log(rotation @ site.xmat.reshape(3, 3).T))
    assert angle <= 0.2 + max(RETRY_TURNS)
    # And the tool's pose is good enough: a grasp and a cut there take the bunch asked about.
    for _ in range(120):
        state = sim.step(command(grippers={ARM: True}))
    for _ in range(150):
        state = sim.step(command(grippers={ARM: True}, scissors={ARM: True}))
    done = [(e.kind, e.bunch) for e in state.events if e.kind in (GRASP_OK, CUT_OK)]
    assert done == [(GRASP_OK, asked), (CUT_OK, asked)]
    assert state.held[ARM] == asked
    assert sim.ground_truth().bunches[other].attached


def test_absent_operator_never_comes() -> None:
    sim = VineyardSim(scenario="absent", seed=0)
    assert not sim.request_help(ARM, sim.spec.target)
    for _ in range(500):
        sim.step(command())
    assert sim.operator.status.state == "absent"
    assert np.abs(sim.data.xfrc_applied).max() < 1e-6


def test_operator_config_validation() -> None:
    from vendemmia.errors import InputError

    with pytest.raises(InputError, match="stiffness"):
        OperatorConfig(stiffness=-1.0)
    with pytest.raises(InputError, match="site"):
        OperatorConfig(site="elbow")


def test_operator_lets_go_when_the_bunch_it_guides_to_leaves_the_vine() -> None:
    # The right arm holds the target at its cut pose; the operator is asked to guide the
    # left arm to the same bunch; the right arm cuts it first.
    sim = VineyardSim(WorldConfig(operator=OperatorConfig(reaction_delay=0.2)), "visible", 3)
    target = sim.spec.target
    position, rotation = _true_cut_pose(sim, target)
    q, err, _ = tool_pose(sim.model, sim.data, sim.state().q, ARM, "tcp", position, rotation)
    assert err < 1e-3
    sim.set_joint_positions(q)
    assert sim.request_help("left", target)
    for _ in range(300):
        sim.step(command(grippers={ARM: True}))
    assert sim.operator.status.state == GUIDING
    for _ in range(300):
        state = sim.step(command(grippers={ARM: True}, scissors={ARM: True}))
    assert any(e.kind == CUT_OK and e.bunch == target for e in state.events)
    assert sim.operator.status.state == RELEASED
    let_go = [e for e in state.events if e.kind == OPERATOR and "left the vine" in e.detail]
    assert len(let_go) == 1 and let_go[0].bunch == target
    sim.step(command(grippers={ARM: True}))
    assert np.abs(sim.data.xfrc_applied).max() < 1e-9


def test_operator_asked_again_starts_over_and_keeps_count_of_its_effort() -> None:
    sim = VineyardSim(WorldConfig(operator=OperatorConfig(reaction_delay=0.2)), "occluded", 0)
    target = sim.spec.target
    assert sim.request_help(ARM, target)
    for _ in range(150):  # 0.2 s to come, then 0.1 s of guiding
        sim.step(command())
    status = sim.operator.status
    assert status.state == GUIDING and status.effort > 0.0
    spent, peak = status.effort, status.peak_force
    assert not sim.request_help("left", target)  # busy with the other arm
    assert sim.request_help(ARM, target)  # asked again about the arm it holds
    again = sim.operator.status
    assert again.state != GUIDING and again.effort == spent and again.peak_force == peak
    for _ in range(150):
        sim.step(command())
    assert sim.operator.status.state == GUIDING and sim.operator.status.effort > spent


def test_a_person_grips_below_the_shoot_and_above_the_berries() -> None:
    from vendemmia.robot.farming_robot import JAW_HALF_HEIGHT
    from vendemmia.world.grip_point import BERRY_MARGIN, grip_depth
    from vendemmia.world.scenario import CUT_BELOW_CANE

    assert grip_depth(0.085, 0.018) == pytest.approx(CUT_BELOW_CANE + 0.018)  # a long stem
    short = grip_depth(0.06, 0.018)
    assert CUT_BELOW_CANE <= short < CUT_BELOW_CANE + 0.018
    fingers_bottom = short + BLADE_OFFSET + JAW_HALF_HEIGHT  # below the junction
    assert fingers_bottom == pytest.approx(0.06 - BERRY_MARGIN)
    assert grip_depth(0.03, 0.018) == CUT_BELOW_CANE  # never above the cut point
    peduncle = np.array([[0.8, 0.0, 1.40], [0.8, 0.0, 1.375], [0.8, 0.0, 1.35], [0.8, 0.0, 1.315]])
    position, rotation = grip_pose(peduncle, np.array([0.0, 0.0, 1.3]), 0.018)
    np.testing.assert_allclose(rotation[:, 2], [0.0, 0.0, 1.0], atol=1e-12)
    blade = position + BLADE_OFFSET * rotation[:, 2]
    assert 1.40 - blade[2] == pytest.approx(grip_depth(0.085, 0.018))
    from vendemmia.errors import InputError

    with pytest.raises(InputError, match="grip_drop"):
        OperatorConfig(grip_drop=0.2)
    with pytest.raises(InputError, match="approach_distance"):
        OperatorConfig(approach_distance=-0.1)


def test_asked_again_a_person_keeps_the_canes_away_from_the_fingers() -> None:
    from vendemmia.world.grip_point import cane_clearance, clear_grip, grip_depth

    peduncle = np.array([[0.8, 0.0, 1.40], [0.8, 0.0, 1.375], [0.8, 0.0, 1.35], [0.8, 0.0, 1.315]])
    robot, drop = np.array([0.0, 0.0, 1.3]), 0.018
    usual = (0.0, grip_depth(0.085, drop))
    assert clear_grip(peduncle, robot, drop, np.zeros((0, 7))) == usual
    position, rotation = grip_pose(peduncle, robot, drop)
    # A shoot beside the stem, in the fingers' sweep; the same a metre above.
    beside = position + 0.03 * rotation[:, 1]
    half = np.array([0.0, 0.0, 0.06])
    shoot = np.array([np.concatenate([beside - half, beside + half, [0.004]])])
    assert cane_clearance(position, rotation, shoot) < 0.0
    turn, depth = clear_grip(peduncle, robot, drop, shoot)
    chosen, chosen_rotation = grip_pose(peduncle, robot, drop, turn, depth)
    assert cane_clearance(chosen, chosen_rotation, shoot) > 0.0
    # The cut point (in the blades' plane, GRIP_DEPTH inside the fingertips) still on the stem.
    on_stem = chosen + BLADE_OFFSET * chosen_rotation[:, 2] - GRIP_DEPTH * chosen_rotation[:, 0]
    np.testing.assert_allclose(on_stem[:2], [0.8, 0.0], atol=1e-9)
    above = shoot + np.array([0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0])
    assert clear_grip(peduncle, robot, drop, above) == usual


def test_asked_again_on_a_real_scene_the_grip_moves_off_the_shoot() -> None:
    """occluded, seed 6, bunch 2: at the usual grip the shoot that runs on past the junction
    crosses between the fingers (seen in a harvest: they stopped at 37 % of their travel at
    every request); the grip chosen when asked again keeps it farther out."""
    from vendemmia.world.grip_point import cane_clearance, cane_segments, clear_grip

    sim = VineyardSim(scenario="occluded", seed=6)
    peduncle = np.asarray(sim.ground_truth().bunches[2].peduncle)
    torso, drop = sim.data.body("torso").xpos, sim.config.operator.grip_drop
    canes = cane_segments(sim.spec.canes)
    usual = cane_clearance(*grip_pose(peduncle, torso, drop), canes)
    again = cane_clearance(*grip_pose(peduncle, torso, drop,
                                      *clear_grip(peduncle, torso, drop, canes)), canes)
    assert usual < -0.01 and again > usual + 0.005


def _pushing_a_still_tool(offset: np.ndarray, config: OperatorConfig, until: float
                          ) -> tuple[object, list[float]]:
    """A simulated operator asked to bring the bare robot's TCP ``offset`` (m) further, the
    tool held still (the model never stepped), until it lets go or ``until`` (s): the
    operator and the norm of its push (N) each tick."""
    from vendemmia.robot import farming_robot_model
    from vendemmia.world.operator import SimulatedOperator

    model = farming_robot_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    tcp = data.site(f"{ARM}_tcp")
    goal = (tcp.xpos + offset, tcp.xmat.reshape(3, 3).copy())
    operator = SimulatedOperator(model, config, np.random.default_rng(0), True,
                                 lambda bunch: goal)
    body = model.body(f"{ARM}_gripper").id
    assert operator.request_help(ARM, 0.0, 0)
    pushes = []
    while operator.status.state in ("approaching", "guiding") and data.time < until:
        data.xfrc_applied[:] = 0.0
        operator.apply(data)
        pushes.append(float(np.linalg.norm(data.xfrc_applied[body, :3])))
        data.time += model.opt.timestep
    return operator, pushes


def test_an_operator_whose_tool_is_stuck_comes_again_from_other_sides() -> None:
    # However the operator pushes, the still tool makes no progress, and a person tries the
    # other approaches, then gives up after its patience.
    config = OperatorConfig(reaction_delay=0.0, patience=30.0, tremor=0.0)
    operator, _ = _pushing_a_still_tool(np.array([0.1, 0.0, 0.05]), config, 40.0)
    status = operator.status
    assert status.approaches == 1 + len(RETRY_TURNS)
    assert status.state == "gave_up" and status.ended_at == pytest.approx(30.0, abs=0.01)
    assert status.final_error > config.tolerance


def test_an_operator_pushing_harder_stays_within_its_force_limit() -> None:
    # Held off its goal, the hand's spring saturates and the persistence pushes harder; the
    # whole push stays within max_force (the persistence used to come on top of the limited
    # spring force: 80 N from a 40 N operator).
    config = OperatorConfig(reaction_delay=0.0, patience=12.0, tremor=0.5)
    operator, pushes = _pushing_a_still_tool(np.array([0.3, 0.0, 0.1]), config, 11.0)
    assert max(pushes) <= config.max_force + 1e-9
    assert max(pushes) >= 0.99 * config.max_force  # it did push as hard as it may
    assert operator.status.peak_force <= config.max_force + 1e-9
