"""A perfect kinematic plant for controller tests: q ← q + Ts·q̇, exactly."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vendemmia.control import ControlOutput, SharedController


def run_loop(
    controller: SharedController,
    q0: np.ndarray,
    ticks: int,
    inputs: Callable[[int, np.ndarray], dict] | None = None,
) -> tuple[np.ndarray, np.ndarray, list[ControlOutput]]:
    """Integrate the controller's command for ``ticks`` periods.

    ``inputs(k, q)`` returns extra keyword arguments for ``tick`` at step k (wrenches,
    targets, modes…). Returns the joint trajectory (ticks+1, n), the commands (ticks, n) and
    the outputs.
    """
    dt = controller.config.dt
    q = np.array(q0, dtype=float)
    qs = [q.copy()]
    commands = []
    outputs = []
    for k in range(ticks):
        kwargs = inputs(k, q) if inputs is not None else {}
        out = controller.tick(q, **kwargs)
        q = q + dt * out.qdot
        qs.append(q.copy())
        commands.append(out.qdot)
        outputs.append(out)
    return np.array(qs), np.array(commands), outputs


def tcp_poses(controller: SharedController, qs: np.ndarray, arm: int) -> list:
    """TCP poses of arm index ``arm`` along a joint trajectory."""
    kin = controller.kinematics
    poses = []
    for q in qs:
        kin.update(q)
        poses.append(kin.tcp_poses()[arm])
    return poses


def tcp_positions(controller: SharedController, qs: np.ndarray, arm: int) -> np.ndarray:
    """TCP positions (m) of arm index ``arm`` along a joint trajectory."""
    return np.array([pose.position for pose in tcp_poses(controller, qs, arm)])


def tcp_rotations(controller: SharedController, qs: np.ndarray, arm: int) -> np.ndarray:
    """TCP rotation matrices of arm index ``arm`` along a joint trajectory."""
    return np.array([pose.rotation for pose in tcp_poses(controller, qs, arm)])
