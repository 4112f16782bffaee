"""The wrist viewing pose for the second look, and the second look itself on rendered scenes.

On ``wrist`` scenes a leaf hides the target's peduncle from the head; the view chosen from the
head's result (never from the simulator's truth), the arm placed there by IK, a wrist frame
rendered and perceived and fused with the head's give a confident cut point within 1.5 cm of
the truth. On ``occluded`` scenes the same procedure gives ``NO_CUT_POINT``. (The test picks
the target among the head's bunches by the truth, as the harvest picks its own target; the
view comes from that bunch's perception alone.)

Run as a script to measure a range of seeds:
``MUJOCO_GL=egl PYTHONPATH=src python tests/test_mission_viewpoint.py wrist 0 40``.
"""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import pytest

from vendemmia.errors import InputError
from vendemmia.geometry import quat_to_matrix
from vendemmia.mission.viewpoint import WristViewPlanner, view_eye
from vendemmia.perception import BunchStatus, Perception
from vendemmia.perception.evaluation import head_view
from vendemmia.robot.farming_robot import JOINT_NAMES
from vendemmia.world.simulation import VineyardSim

WRIST_SEEDS = (0, 1, 2)
OCCLUDED_SEEDS = (0, 1)


def second_look(sim, perception, planner, scenario, seed):
    """Head look, the chosen wrist view, the fused result: (truth, head bunch, view, fused
    bunch); the bunches are the results' nearest to the true target (None if lost)."""
    sim.reset(scenario, seed)
    q = head_view(sim)
    sim.set_joint_positions(q)
    truth = sim.ground_truth()
    frame = sim.render("head_camera")
    head = perception.perceive(frame)

    def nearest(result):
        if not result.bunches:
            return None
        bp = min(result.bunches, key=lambda b: float(np.linalg.norm(
            b.bunch.centroid - truth.target_bunch.center)))
        return bp if np.linalg.norm(bp.bunch.centroid - truth.target_bunch.center) < 0.08 \
            else None

    seen = nearest(head)
    if seen is None:
        return truth, None, None, None
    view = planner.choose(seen, q, frame.camera_to_world[:3, 3])
    if view is None:
        return truth, seen, None, None
    sim.set_joint_positions(view.q)
    wrist = perception.perceive(sim.render(view.camera))
    return truth, seen, view, nearest(perception.fuse([head, wrist]))


@pytest.fixture(scope="module")
def planner():
    return WristViewPlanner()


def _bunch_at(cut_point):
    """A head-view perception of a bunch whose peduncle was not seen, its cut point
    predicted at ``cut_point``."""
    from vendemmia.perception.prior import TYPICAL_LENGTH, predict_peduncle
    from vendemmia.perception.types import BunchEstimate, BunchPerception

    cut = np.asarray(cut_point, dtype=float)
    top = cut - np.array([0.0, 0.0, TYPICAL_LENGTH - 0.015])
    est = BunchEstimate(top - np.array([0.0, 0.0, 0.08]), np.array([0.1, 0.1, 0.16]), top,
                        0.99, None, "head_camera", 0.8, 500)
    return BunchPerception(est, BunchStatus.PEDUNCLE_PREDICTED, None, None,
                           predict_peduncle(est), ("head_camera",))


HEAD_EYE = np.array([0.1, 0.0, 1.55])
Q0 = np.zeros(len(JOINT_NAMES))  # arms stretched out forward, torso down


def test_view_geometry_and_tcp_pose_on_the_robot_model(planner) -> None:
    bunch = _bunch_at([0.72, -0.08, 1.42])
    views = planner.candidates(bunch, Q0, HEAD_EYE, limit=4)
    assert views
    model = planner.model
    data = mujoco.MjData(model)
    qadr = model.jnt_qposadr[[model.joint(n).id for n in JOINT_NAMES]]
    for view in views:
        # The eye at the distance, from aside, slightly below or level, looking at the point.
        offset = view.eye - view.look_at
        assert np.linalg.norm(offset) == pytest.approx(0.3, abs=1e-9)
        toward_head = (HEAD_EYE - view.look_at)[:2]
        cos = offset[:2] @ toward_head / np.linalg.norm(offset[:2]) / np.linalg.norm(
            toward_head)
        assert np.degrees(np.arccos(cos)) == pytest.approx(abs(np.degrees(view.azimuth)),
                                                           abs=1e-6)
        assert 25.0 <= abs(np.degrees(view.azimuth)) <= 75.0
        assert view.elevation <= np.radians(10.0)
        # The IK solution respects the joint limits and puts the camera and TCP there.
        lo, hi = model.jnt_range[[model.joint(n).id for n in JOINT_NAMES]].T
        limited = model.jnt_limited[[model.joint(n).id for n in JOINT_NAMES]].astype(bool)
        assert np.all(view.q[limited] >= lo[limited] - 1e-9)
        assert np.all(view.q[limited] <= hi[limited] + 1e-9)
        data.qpos[qadr] = view.q
        mujoco.mj_kinematics(model, data)
        cam = model.camera(view.camera).id
        body = model.cam_bodyid[cam]
        r_cam = data.xmat[body].reshape(3, 3)
        eye = data.xpos[body] + r_cam @ model.cam_pos[cam]
        assert np.linalg.norm(eye - view.eye) < 0.01
        axis = r_cam[:, 0]
        to_target = (view.look_at - eye) / np.linalg.norm(view.look_at - eye)
        assert axis @ to_target > np.cos(0.1)
        site = model.site(f"{view.arm}_tcp").id
        assert np.linalg.norm(data.site_xpos[site] - view.tcp_position) < 0.015
        r_tcp = data.site_xmat[site].reshape(3, 3)
        r_want = quat_to_matrix(view.tcp_orientation)
        angle = np.arccos(np.clip((np.trace(r_want.T @ r_tcp) - 1.0) / 2.0, -1.0, 1.0))
        assert angle < 0.1


def test_the_arm_on_the_bunch_side_first(planner) -> None:
    right = planner.choose(_bunch_at([0.72, -0.15, 1.42]), Q0, HEAD_EYE)
    left = planner.choose(_bunch_at([0.72, 0.15, 1.42]), Q0, HEAD_EYE)
    assert right.arm == "right" and right.eye[1] < -0.15
    assert left.arm == "left" and left.eye[1] > 0.15


def test_out_of_reach_gives_none() -> None:
    planner = WristViewPlanner(azimuths_deg=(50.0,), elevations_deg=(-8.0, 0.0))
    assert planner.choose(_bunch_at([2.5, 0.0, 1.4]), Q0, HEAD_EYE) is None


def test_bad_inputs(planner) -> None:
    bunch = _bunch_at([0.72, 0.0, 1.42])
    with pytest.raises(InputError) as e:
        planner.choose(bunch, np.zeros(5), HEAD_EYE)
    assert e.value.field == "q"
    with pytest.raises(InputError) as e:
        planner.choose(bunch, Q0, [0.1, 0.0, np.nan])
    assert e.value.field == "seen_from"
    with pytest.raises(InputError) as e:
        planner.choose("bunch", Q0, HEAD_EYE)
    assert e.value.field == "bunch"
    with pytest.raises(InputError) as e:
        view_eye([0.7, 0.0, 1.4], [0.7, 0.0, 1.8], 0.5, 0.0)
    assert e.value.field == "seen_from"
    with pytest.raises(InputError) as e:
        WristViewPlanner(distance=-0.3)
    assert e.value.field == "distance"


@pytest.fixture(scope="module")
def looks():
    sim, perception = VineyardSim(), Perception()
    planner = WristViewPlanner()
    out = {("wrist", s): second_look(sim, perception, planner, "wrist", s)
           for s in WRIST_SEEDS}
    out.update({("occluded", s): second_look(sim, perception, planner, "occluded", s)
                for s in OCCLUDED_SEEDS})
    sim.close()
    return out


@pytest.mark.parametrize("seed", WRIST_SEEDS)
def test_second_look_finds_the_hidden_peduncle(looks, seed) -> None:
    truth, seen, view, fused = looks[("wrist", seed)]
    assert seen is not None and seen.status is BunchStatus.PEDUNCLE_PREDICTED
    assert view is not None
    assert fused is not None and fused.status is BunchStatus.CUT_POINT
    assert fused.cut_point.score >= 0.9
    err = float(np.linalg.norm(fused.cut_point.position - truth.target_bunch.cut_point))
    assert err <= 0.015, err


@pytest.mark.parametrize("seed", OCCLUDED_SEEDS)
def test_second_look_at_a_wrapped_peduncle_gives_no_cut_point(looks, seed) -> None:
    _, seen, view, fused = looks[("occluded", seed)]
    assert seen is not None and seen.status is BunchStatus.PEDUNCLE_PREDICTED
    assert view is not None
    assert fused is not None
    assert fused.status is BunchStatus.NO_CUT_POINT
    assert fused.cut_point is None


def _measure(scenario: str, first: int, last: int) -> None:
    sim, perception, planner = VineyardSim(), Perception(), WristViewPlanner()
    right = confident = 0
    for seed in range(first, last):
        truth, seen, view, fused = second_look(sim, perception, planner, scenario, seed)
        err = None
        if fused is not None and fused.cut_point is not None:
            confident += 1
            err = float(np.linalg.norm(fused.cut_point.position - truth.target_bunch.cut_point))
            right += err <= 0.015
        print(seed, None if seen is None else seen.status.value,
              None if view is None else f"{view.arm} {np.degrees(view.azimuth):+.0f}°",
              None if fused is None else fused.status.value,
              "" if err is None else f"{100 * err:.2f} cm", flush=True)
    n = last - first
    print(f"{scenario}: confident {confident}/{n}, within 1.5 cm {right}/{n}")
    sim.close()


if __name__ == "__main__":
    _measure(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
