"""Grasp and cut: they work only where the tools really are, as the tools really are."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vendemmia.geometry import look_at_rotation, quat_to_matrix, rotation_exp
from vendemmia.robot.farming_robot import BLADE_REACH, FINGER_TRAVEL, GRIP_DEPTH
from vendemmia.robot.tool import cut_pose, horizontal_approach
from vendemmia.world.reach import tool_pose
from vendemmia.world.simulation import VineyardSim, command
from vendemmia.world.state import CUT_FAILED, CUT_OK, DROPPED, GRASP_FAILED, GRASP_OK, HARVESTED
from vendemmia.world.tool_rules import grasp_verdict

ARM = "right"
FORWARD = look_at_rotation([1.0, 0.0, 0.0])  # tool x forward, tool z up


def _true_cut_pose(sim: VineyardSim) -> tuple[np.ndarray, np.ndarray]:
    """cut_pose of the target's true cut point, approached horizontally from the torso."""
    truth = sim.ground_truth().target_bunch
    stem = truth.peduncle[0] - truth.peduncle[1]  # toward the cane
    torso = sim.data.body("torso").xpos
    point = truth.cut_point
    return cut_pose(point, stem, horizontal_approach(point, torso))


def _place(sim: VineyardSim, position: np.ndarray, rotation: np.ndarray) -> None:
    q, err, rot_err = tool_pose(sim.model, sim.data, sim.state().q, ARM, "tcp", position,
                                rotation)
    assert err < 1e-3 and rot_err < 1e-2
    sim.set_joint_positions(q)


def _run(sim: VineyardSim, n: int, **flags):
    state = None
    for _ in range(n):
        state = sim.step(command(**flags))
    return state


def _grasp_and_cut(sim: VineyardSim):
    _run(sim, 120, grippers={ARM: True})
    return _run(sim, 150, grippers={ARM: True}, scissors={ARM: True})


def _events(state, kind: str) -> list:
    return [e for e in state.events if e.kind == kind]


def _carry_to(sim: VineyardSim, goal: np.ndarray, steps: int = 2000):
    state = sim.state()
    q_goal, _, _ = tool_pose(sim.model, sim.data, state.q, ARM, "tcp", goal, FORWARD)
    for _ in range(steps):
        v = np.clip(3.0 * (q_goal - state.q), -0.8, 0.8)
        state = sim.step(command(v, grippers={ARM: True}, scissors={ARM: True}))
    return state


def test_grasp_and_cut_at_the_cut_pose_then_harvest() -> None:
    sim = VineyardSim(scenario="visible", seed=3)
    target = sim.ground_truth().target_bunch
    _place(sim, *_true_cut_pose(sim))
    state = _grasp_and_cut(sim)
    assert len(_events(state, GRASP_OK)) == 1 and len(_events(state, CUT_OK)) == 1
    assert state.held[ARM] == target.index
    # Carry it over the crate and let go: it lands inside and is counted, once.
    c = sim.spec.container
    state = _carry_to(sim, np.array([c.center[0], c.center[1], c.top_height + 0.3]))
    assert state.held[ARM] == target.index
    state = _run(sim, 1500)
    assert target.index in state.harvested
    assert [e.bunch for e in _events(state, HARVESTED)] == [target.index]
    assert not _events(state, DROPPED)


def test_fingers_in_front_of_the_peduncle_do_not_hold_it() -> None:
    # The old rule held a peduncle 2 cm in front of the fingertips.
    sim = VineyardSim(scenario="visible", seed=3)
    position, rotation = _true_cut_pose(sim)
    _place(sim, position - (GRIP_DEPTH + 0.02) * rotation[:, 0], rotation)
    state = _run(sim, 150, grippers={ARM: True})
    assert state.held[ARM] is None
    (failed,) = _events(state, GRASP_FAILED)
    assert "in front of the fingertips" in failed.detail and "2.0 cm" in failed.detail


def test_a_tool_turned_90_degrees_neither_holds_nor_cuts() -> None:
    sim = VineyardSim(scenario="visible", seed=3)
    position, rotation = _true_cut_pose(sim)
    turned = rotation @ rotation_exp(np.array([np.pi / 2, 0.0, 0.0]))  # about the approach
    _place(sim, position, turned)
    state = _grasp_and_cut(sim)
    assert state.held[ARM] is None and not _events(state, CUT_OK)
    assert len(_events(state, GRASP_FAILED)) == 1 and len(_events(state, CUT_FAILED)) == 1
    assert sim.ground_truth().target_bunch.attached


def test_jaws_among_the_berries_do_not_hold_the_rachis() -> None:
    # The old rule held "by rachis" with the jaws 4 cm below the rachis' top.
    sim = VineyardSim(scenario="visible", seed=3)
    truth = sim.ground_truth().target_bunch
    down = -quat_to_matrix(truth.quat)[:, 2]
    _, rotation = _true_cut_pose(sim)
    among = truth.position + 0.04 * down + GRIP_DEPTH * rotation[:, 0]
    _place(sim, among, rotation)
    # The rules' verdict on the placed tool, from the ground truth alone.
    tcp = sim.data.site(f"{ARM}_tcp")
    origin, rot = tcp.xpos.copy(), tcp.xmat.reshape(3, 3).copy()
    spec = sim.spec.bunches[truth.index]
    bunch_rot = quat_to_matrix(truth.quat)
    stem = np.vstack([truth.peduncle, truth.position + 0.85 * spec.rachis_length * down])
    berries = truth.position + spec.berry_positions @ bunch_rot.T
    verdict = grasp_verdict((stem - origin) @ rot, ("ped0", "ped1", "ped2", "rachis"),
                            (truth.position - origin) @ rot, (berries - origin) @ rot,
                            spec.berry_radii, 0.002, 0.5)
    assert not verdict.ok and "berr" in verdict.reason
    # Placed among the berries the fingers push the bunch about (or are blocked by it);
    # either way they hold nothing, and say so once.
    state = _run(sim, 300, grippers={ARM: True})
    assert state.held[ARM] is None and len(_events(state, GRASP_FAILED)) == 1


@pytest.mark.parametrize(("shift", "rule"), [
    ("front", "beyond the blades' tips"),
    ("side", "beside the blades"),
])
def test_scissors_2cm_off_do_not_cut(shift: str, rule: str) -> None:
    sim = VineyardSim(scenario="visible", seed=3)
    target = sim.ground_truth().target_bunch
    position, rotation = _true_cut_pose(sim)
    if shift == "front":  # the peduncle 2 cm beyond the blades' tips
        offset = -(GRIP_DEPTH + BLADE_REACH + 0.02) * rotation[:, 0]
    else:  # the peduncle 2 cm beside the open blades
        offset = (0.024 + 0.02) * rotation[:, 1]
    _place(sim, position + offset, rotation)
    state = _run(sim, 200, scissors={ARM: True})
    (failed,) = _events(state, CUT_FAILED)
    assert rule in failed.detail and not _events(state, CUT_OK)
    truth = sim.ground_truth().target_bunch
    assert truth.attached
    assert np.linalg.norm(truth.position - target.position) < 0.01  # still hanging


def test_bunch_released_elsewhere_is_dropped_once() -> None:
    sim = VineyardSim(scenario="visible", seed=3)
    target = sim.ground_truth().target_bunch
    _place(sim, *_true_cut_pose(sim))
    _grasp_and_cut(sim)
    state = _run(sim, 1200)  # open the gripper in place: the bunch falls to the ground
    assert target.index not in state.harvested
    assert [e.bunch for e in _events(state, DROPPED)] == [target.index]
    assert not _events(state, HARVESTED)
    assert sim.ground_truth().target_bunch.position[2] < 0.3


def _robot_constraint_rows(sim: VineyardSim) -> int:
    """Constraint rows that are not a bunch hanging from its cane (those come and go as
    the bunches fall asleep)."""
    d, m = sim.data, sim.model
    stems = {m.equality(f"{b.name}_stem").id for b in sim.spec.bunches}
    return sum(1 for i in range(d.nefc)
               if not (d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
                       and d.efc_id[i] in stems))


def test_tools_move_as_one_and_rest_off_their_stops() -> None:
    # Each finger has its own servo, commanded alike: free, they close together (within a
    # micron) and reach the closed position; at either end of their travel the tools stay
    # off their joint stops, so the robot adds no constraint to solve (once the bunches
    # sleep, none is left).
    sim = VineyardSim(scenario="visible", seed=2)
    for _ in range(200):
        sim.step(command())
    assert _robot_constraint_rows(sim) == 0
    for _ in range(250):
        state = sim.step(command(grippers={"left": True}, scissors={"right": True}))
    a = sim.data.joint("left_finger_a").qpos[0]
    b = sim.data.joint("left_finger_b").qpos[0]
    assert abs(a - b) < 1e-6 and state.gripper["left"] > 0.99 and state.scissors["right"] > 0.99
    assert _robot_constraint_rows(sim) == 0  # closed: off the far stops too
    for _ in range(1500):  # the bunches fall asleep: the physics has no constraint left
        sim.step(command(grippers={"left": True}, scissors={"right": True}))
    assert sim.data.nefc == 0
    sim.close()


def test_fingers_blocked_then_freed_close_on_the_stem_between_them() -> None:
    # Something stops the fingers short (here a stop on finger a at 30 % of its travel):
    # they say so once; when it gives way they close, and what is then between the jaws is
    # held (the tool stays commanded closed: a real gripper does not forget it was closing).
    sim = VineyardSim(scenario="visible", seed=3)
    target = sim.ground_truth().target_bunch
    _place(sim, *_true_cut_pose(sim))
    joint = sim.model.joint(f"{ARM}_finger_a").id
    free_range = sim.model.jnt_range[joint].copy()
    sim.model.jnt_range[joint, 1] = 0.3 * FINGER_TRAVEL
    state = _run(sim, 400, grippers={ARM: True})  # 0.8 s, past the tools' 0.5 s
    (blocked,) = _events(state, GRASP_FAILED)
    assert "blocked at" in blocked.detail and state.held[ARM] is None
    sim.model.jnt_range[joint] = free_range
    state = _run(sim, 200, grippers={ARM: True})
    assert state.held[ARM] == target.index
    assert len(_events(state, GRASP_OK)) == 1 and len(_events(state, GRASP_FAILED)) == 1


def test_fingers_blocked_then_freed_on_nothing_fail_once() -> None:
    sim = VineyardSim(scenario="visible", seed=3)
    position, rotation = _true_cut_pose(sim)
    _place(sim, position - (GRIP_DEPTH + 0.02) * rotation[:, 0], rotation)  # stem in front
    joint = sim.model.joint(f"{ARM}_finger_a").id
    free_range = sim.model.jnt_range[joint].copy()
    sim.model.jnt_range[joint, 1] = 0.3 * FINGER_TRAVEL
    _run(sim, 400, grippers={ARM: True})
    sim.model.jnt_range[joint] = free_range
    state = _run(sim, 200, grippers={ARM: True})
    assert state.held[ARM] is None
    (failed,) = _events(state, GRASP_FAILED)
    assert "blocked" in failed.detail
