"""Kinematic helpers to pose the robot's cameras and tools (setup and tests, not control).

``head_look_at`` gives head pan/tilt that point the head camera at a world point;
``solve_pose`` is a damped-least-squares inverse kinematics on a scratch copy of the
simulation's data (the simulation itself is not touched) for a point on a body and,
optionally, the body's orientation.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from vendemmia.errors import InputError
from vendemmia.geometry import look_at_rotation, rotation_log
from vendemmia.robot.farming_robot import JOINT_NAMES, arm_joint_names
from vendemmia.validation import FloatArray, as_vector


def head_look_at(model: mujoco.MjModel, data: mujoco.MjData, q: FloatArray,
                 point: ArrayLike, iterations: int = 4) -> FloatArray:
    """``q`` with head pan/tilt set so the head camera's axis passes through ``point``."""
    target = as_vector("point", point, 3)
    scratch = mujoco.MjData(model)
    scratch.qpos[:] = data.qpos
    qadr = model.jnt_qposadr[[model.joint(n).id for n in JOINT_NAMES]]
    out = np.array(q, dtype=float)
    pan_i, tilt_i = JOINT_NAMES.index("head_pan"), JOINT_NAMES.index("head_tilt")
    cam = model.camera("head_camera").id
    for _ in range(iterations):
        scratch.qpos[qadr] = out
        mujoco.mj_kinematics(model, scratch)
        body = model.cam_bodyid[cam]
        # Heading relative to the camera's current frame.
        rot = scratch.xmat[body].reshape(3, 3)
        pos = scratch.xpos[body] + rot @ model.cam_pos[cam]
        local = rot.T @ (target - pos)
        out[pan_i] += math.atan2(local[1], local[0])
        out[tilt_i] -= math.atan2(local[2], math.hypot(local[0], local[1]))
        lo, hi = model.jnt_range[model.joint("head_pan").id]
        out[pan_i] = float(np.clip(out[pan_i], lo, hi))
        lo, hi = model.jnt_range[model.joint("head_tilt").id]
        out[tilt_i] = float(np.clip(out[tilt_i], lo, hi))
    return out


def solve_pose(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    q: FloatArray,
    body: str,
    point_local: ArrayLike,
    target: ArrayLike,
    rotation: FloatArray | None = None,
    joints: tuple[str, ...] | None = None,
    iterations: int = 300,
    orientation_weight: float = 0.3,
) -> tuple[FloatArray, float, float]:
    """IK: joints ``joints`` of ``q`` (21,) so that ``point_local`` (in ``body``'s frame)
    reaches ``target`` and ``body``'s frame has ``rotation`` (if given).

    Returns (q, position error m, orientation error rad).
    """
    goal = as_vector("target", target, 3)
    local = as_vector("point_local", point_local, 3)
    if joints is None:
        raise InputError("joints", "name the joints to move")
    scratch = mujoco.MjData(model)
    scratch.qpos[:] = data.qpos
    ids = [model.joint(n).id for n in JOINT_NAMES]
    qadr = model.jnt_qposadr[ids]
    sel = np.array([JOINT_NAMES.index(j) for j in joints])
    dofs = model.jnt_dofadr[[ids[i] for i in sel]]
    lo = model.jnt_range[[ids[i] for i in sel], 0]
    hi = model.jnt_range[[ids[i] for i in sel], 1]
    bid = model.body(body).id
    out = np.array(q, dtype=float)
    jp = np.zeros((3, model.nv))
    jr = np.zeros((3, model.nv))
    pos_err = rot_err = np.inf
    for _ in range(iterations):
        scratch.qpos[qadr] = out
        mujoco.mj_kinematics(model, scratch)
        mujoco.mj_comPos(model, scratch)
        r = scratch.xmat[bid].reshape(3, 3)
        p = scratch.xpos[bid] + r @ local
        e_pos = goal - p
        pos_err = float(np.linalg.norm(e_pos))
        mujoco.mj_jac(model, scratch, jp, jr, p, bid)
        if rotation is not None:
            e_rot = rotation_log(rotation @ r.T)
            rot_err = float(np.linalg.norm(e_rot))
            err = np.concatenate([e_pos, orientation_weight * e_rot])
            jac = np.vstack([jp[:, dofs], orientation_weight * jr[:, dofs]])
        else:
            rot_err = 0.0
            err = e_pos
            jac = jp[:, dofs]
        if pos_err < 1e-5 and rot_err < 1e-4:
            break
        lam = 1e-3
        dq = jac.T @ np.linalg.solve(jac @ jac.T + lam * np.eye(len(err)), err)
        step = float(np.max(np.abs(dq)))
        if step > 0.2:
            dq *= 0.2 / step
        out[sel] = np.clip(out[sel] + dq, lo, hi)
    return out, pos_err, rot_err


def arm_ik_joints(arm: str, lift: bool = True) -> tuple[str, ...]:
    """The joints an arm IK may move: the arm's seven (and the torso lift)."""
    return (("torso_lift",) if lift else ()) + arm_joint_names(arm)


def wrist_camera_view(model: mujoco.MjModel, data: mujoco.MjData, q: FloatArray, arm: str,
                      eye: ArrayLike, look_at: ArrayLike) -> tuple[FloatArray, float, float]:
    """IK placing ``arm``'s wrist camera at ``eye`` looking at ``look_at`` (image up ≈ up)."""
    e = as_vector("eye", eye, 3)
    t = as_vector("look_at", look_at, 3)
    rot = look_at_rotation(t - e)
    cam = model.camera(f"{arm}_wrist_camera").id
    body = model.body(model.cam_bodyid[cam]).name
    return solve_pose(model, data, q, body, model.cam_pos[cam], e, rot,
                      arm_ik_joints(arm), orientation_weight=0.5)


def tool_pose(model: mujoco.MjModel, data: mujoco.MjData, q: FloatArray, arm: str,
              site: str, target: ArrayLike, rotation: FloatArray | None = None
              ) -> tuple[FloatArray, float, float]:
    """IK placing ``arm``'s ``site`` ("tcp" or "blade") at ``target`` (gripper frame rotation
    ``rotation`` if given)."""
    sid = model.site(f"{arm}_{site}").id
    body = model.body(model.site_bodyid[sid]).name
    return solve_pose(model, data, q, body, model.site_pos[sid], target, rotation,
                      arm_ik_joints(arm), orientation_weight=0.3)
