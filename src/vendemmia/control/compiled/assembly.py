"""The compiled part of the control tick: the hierarchy's rows from the robot's kinematics.

:func:`assemble_hierarchy` builds, for one tick, what the compiled engine hands the solver:
the velocity box and two levels of equality rows, in the solver's variable u (q̇ itself, or
q̇ with the tracked base's (ẋ, ẏ) folded into one forward speed):

    box:          CBF joint limits ∩ velocity limits (Eq. 9–12), then reduced to u
    interaction:  per arm, (K_M/Ts + K_D) J q̇ = admittance (Eq. 24) or hand-guiding (Eq. 25)
    redundancy:   the weighted head gaze (when a point is given) and the posture

Each task's arithmetic lives in its own module (:mod:`vendemmia.tasks`) as a compiled
function that the task's class uses too; this module only gathers the inputs and places the
rows. :func:`command_from_solution` maps the solution back to q̇ and the TCP twists J q̇;
:func:`run_tick` is the whole tick on the buffers of a tick table, which the engine
(:mod:`vendemmia.control.compiled.engine`) preallocates. The reference engine
(:mod:`vendemmia.control.reference`) is the same tick in NumPy, task by task.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from vendemmia.control.compiled.tick_table import buffer, scalar_slot
from vendemmia.hqp.compiled_check import certify_in_place
from vendemmia.robot.compiled_kinematics import forward_into
from vendemmia.tasks.admittance import admittance_target_into
from vendemmia.tasks.gaze import gaze_rows_into
from vendemmia.tasks.hand_guiding import hand_guiding_target_into
from vendemmia.tasks.joint_limits import cbf_box_into
from vendemmia.tasks.planar_base import expand_into, reduce_box_into, reduce_columns_into
from vendemmia.tasks.posture import posture_target_into
from vendemmia.validation import PHYSICAL_LIMIT, FloatArray

__all__ = [
    "BAD_READING_FIELDS",
    "BASE_NONE",
    "assemble_hierarchy",
    "command_from_solution",
    "run_tick",
]

#: ``base[0]`` when the robot has no planar base (u is q̇ itself).
BASE_NONE = -1
#: What a negative return value of :func:`assemble_hierarchy` says is not finite (a
#: reading: or beyond ±PHYSICAL_LIMIT).
BAD_READING_FIELDS = {-1: "hierarchy", -2: "q", -3: "qdot", -4: "wrenches", -5: "gaze_target"}


@nb.njit(cache=True, nogil=True)
def _bounded(array: FloatArray) -> bool:
    """Every entry finite and within ±PHYSICAL_LIMIT (a NaN compares False)."""
    for value in array.flat:
        if not abs(value) <= PHYSICAL_LIMIT:
            return False
    return True


@nb.njit(cache=True, nogil=True)
def _to_u(matrix: FloatArray, base: np.ndarray, kept: np.ndarray, yaw: float,
          out: FloatArray) -> None:
    """Rows on q̇ as rows on u, into ``out``."""
    if base[0] == BASE_NONE:
        out[:, :] = matrix
    else:
        reduce_columns_into(matrix, kept, base[0], base[1], base[3], yaw, out)


@nb.njit(cache=True, nogil=True)
def assemble_hierarchy(
    q: FloatArray,
    model: int,
    data: int,
    qpos: FloatArray,
    qpos_index: np.ndarray,
    jacobian_sites: np.ndarray,
    jacobians: FloatArray,
    dof_index: np.ndarray,
    site_xpos: FloatArray,
    site_xmat: FloatArray,
    tcp_sites: np.ndarray,
    head_site: int,
    wrenches: FloatArray,
    qdot: FloatArray,
    previous_twists: FloatArray,
    hand_guided: np.ndarray,
    targets: FloatArray,
    gaze_target: FloatArray,
    gains: FloatArray,
    limits: FloatArray,
    nominal: FloatArray,
    pulled: np.ndarray,
    posture_rows: np.ndarray,
    scalars: FloatArray,
    base: np.ndarray,
    kept: np.ndarray,
    jacobian: FloatArray,
    q_rows: FloatArray,
    rows: FloatArray,
    row_targets: FloatArray,
    box: FloatArray,
    poses: FloatArray,
    relaxation: FloatArray,
) -> int:
    """Assemble one tick's hierarchy; return its number of rows, or a negative code when a
    reading is not finite or beyond ±PHYSICAL_LIMIT, or a row is not finite (see
    :data:`BAD_READING_FIELDS`).

    One compiled function of ≈ 130 lines, left whole: its body is ≈ 50 lines (the tasks'
    arithmetic is in :mod:`vendemmia.tasks`, the redundancy rows in ``_redundancy_into``),
    the rest its 33 arguments and their documentation, and splitting the kernel further
    would move the tick's compiled code path for no reader's gain.

    Args:
        q: joint positions (rad or m), controlled-joint order (n,).
        model, data, qpos, qpos_index: the kinematics' MjModel and MjData (addresses), its
            qpos and where q goes in it: the kinematics run here (robot.compiled_kinematics).
        jacobian_sites, jacobians: the TCP sites then the head camera's, and the buffer
            (6 per site, nv) their Jacobians over all dofs go to (rows [linear; angular],
            world frame); the head camera's is computed only when a gaze point is given.
        dof_index: the model dof of every controlled joint (n,).
        site_xpos, site_xmat: MuJoCo's site positions (nsite, 3) and orientations (nsite, 9).
        tcp_sites: site id of every arm's TCP; head_site: the head camera's site id.
        wrenches: h per arm (arms, 6) [N; N·m], world frame, about the TCP.
        qdot: measured joint velocities (n,), or an empty array: then ``previous_twists``
            (arms, 6) is v_p; otherwise v_p = J q̇ is written into ``previous_twists``.
        hand_guided: per arm 1 in hand-guiding mode (Eq. 25), 0 autonomous (Eq. 24).
        targets: per arm the packed sample (arms, 24) (see EndEffectorTarget.packed).
        gaze_target: the point for the head camera (3,) (m), or an empty array for none.
        gains: rows K_M, K_M/Ts, K_D, K_P, K_M/Ts + K_D (5, 6).
        limits: rows q_min, q_max, q̇_min, q̇_max, φ (5, n).
        nominal, pulled: the posture q_nom (n,) and the joints it pulls (see PostureTask).
        posture_rows: the joints that keep a posture row when the gaze is active.
        scalars: [posture gain k, gaze gain, gaze weight].
        base: [x, y, yaw, forward] indices of a planar base (x = BASE_NONE: none).
        kept: the columns of q̇ kept in u (n_u,).
        jacobian: out, the controlled-joint TCP Jacobian (6·arms, n).
        q_rows: scratch (≥ 2 + n, n).
        rows, row_targets: out, the levels' rows on u and their targets, stacked:
            interaction first (6·arms rows), then redundancy.
        box: out (5, n): rows lower, upper on u (first n_u entries), the CBF box on q̇
            (lower, upper) and the relaxation of each CBF bound (Eq. 12).
        poses: out (arms, 12): per arm the TCP position (3) and rotation (9, row-major).
        relaxation: out (1,): the largest CBF relaxation.
    """
    if not _bounded(q):
        return -2
    if not _bounded(qdot):
        return -3
    if not _bounded(wrenches):
        return -4
    if not _bounded(gaze_target):
        return -5
    n = q.shape[0]
    arms = tcp_sites.shape[0]
    use_gaze = gaze_target.shape[0] == 3
    forward_into(model, data, qpos, q, qpos_index,
                 jacobian_sites if use_gaze else jacobian_sites[:arms], jacobians)
    yaw = q[base[2]] if base[0] != BASE_NONE else 0.0
    for r in range(6 * arms):
        for j in range(n):
            jacobian[r, j] = jacobians[r, dof_index[j]]
    if qdot.shape[0] == n:
        _twists_into(jacobian, qdot, previous_twists)

    # Interaction: per arm 6 rows (K_M/Ts + K_D) J and the target of Eq. 24 or Eq. 25.
    row_scale = gains[4]
    for k in range(arms):
        site = tcp_sites[k]
        poses[k, :3] = site_xpos[site]
        poses[k, 3:12] = site_xmat[site]
        out = row_targets[6 * k : 6 * k + 6]
        if hand_guided[k]:
            hand_guiding_target_into(previous_twists[k], wrenches[k], gains[1], out)
        else:
            admittance_target_into(
                site_xpos[site], site_xmat[site].reshape(3, 3), targets[k],
                previous_twists[k], wrenches[k], gains[0], gains[1], gains[2], gains[3], out,
            )
        for i in range(6):
            for j in range(n):
                q_rows[i, j] = row_scale[i] * jacobian[6 * k + i, j]
        _to_u(q_rows[:6], base, kept, yaw, rows[6 * k : 6 * k + 6])

    # Redundancy: the weighted gaze (2 rows), then the posture (identity rows).
    m = 6 * arms
    head_site_jacobian = jacobians[6 * arms : 6 * arms + 6] if use_gaze else jacobians[:0]
    m += _redundancy_into(
        q=q, gaze_target=gaze_target, head_jacobian=head_site_jacobian, dof_index=dof_index,
        head_position=site_xpos[head_site], head_rotation=site_xmat[head_site].reshape(3, 3),
        nominal=nominal, pulled=pulled, posture_rows=posture_rows, scalars=scalars,
        base=base, kept=kept, yaw=yaw, q_rows=q_rows, rows=rows[m:],
        row_targets=row_targets[m:],
    )

    # The box on q̇, then on u.
    cbf_box_into(q, limits[0], limits[1], limits[2], limits[3], limits[4], box[2], box[3],
                 box[4])
    if base[0] == BASE_NONE:
        box[0, :] = box[2]
        box[1, :] = box[3]
    else:
        reduce_box_into(box[2], box[3], kept, base[0], base[1], base[3], yaw, box[0], box[1])
    relaxation[0] = box[4].max()

    if not (_finite(rows[:m]) and _finite(row_targets[:m])):
        return -1
    return m


@nb.njit(cache=True, nogil=True, inline="always")  # (see hqp.active_set)
def _finite(array: FloatArray) -> bool:
    """Every entry finite."""
    for value in array.flat:
        if not np.isfinite(value):
            return False
    return True


@nb.njit(cache=True, nogil=True, inline="always")  # (see hqp.active_set)
def _redundancy_into(
    q: FloatArray, gaze_target: FloatArray, head_jacobian: FloatArray, dof_index: np.ndarray,
    head_position: FloatArray, head_rotation: FloatArray, nominal: FloatArray,
    pulled: np.ndarray, posture_rows: np.ndarray, scalars: FloatArray, base: np.ndarray,
    kept: np.ndarray, yaw: float, q_rows: FloatArray, rows: FloatArray,
    row_targets: FloatArray,
) -> int:
    """Write the redundancy level's rows on u and their targets from the top of ``rows`` and
    ``row_targets``: the gaze's two rows, weighted (when ``gaze_target`` has 3 entries; the
    head camera's site Jacobian ``head_jacobian`` over all dofs, its pose), then the
    posture's identity rows — with the gaze, those of ``posture_rows`` only (the head's joints
    are left to it). Returns the number of rows; ``q_rows`` is scratch."""
    n = q.shape[0]
    m = 0
    posture_targets = np.empty(n)
    posture_target_into(q, nominal, pulled, scalars[0], posture_targets)
    use_gaze = gaze_target.shape[0] == 3
    if use_gaze:
        angular = np.empty((3, n))
        for i in range(3):
            for j in range(n):
                angular[i, j] = head_jacobian[3 + i, dof_index[j]]
        gaze_rows_into(angular, head_position, head_rotation, gaze_target, scalars[1],
                       scalars[2], q_rows[:2], row_targets[:2])
        m = 2
    for a in range(posture_rows.shape[0] if use_gaze else n):
        j = posture_rows[a] if use_gaze else a
        q_rows[m, :] = 0.0
        q_rows[m, j] = 1.0
        row_targets[m] = posture_targets[j]
        m += 1
    _to_u(q_rows[:m], base, kept, yaw, rows[:m])
    return m


@nb.njit(cache=True, nogil=True)
def command_from_solution(
    u: FloatArray, q: FloatArray, base: np.ndarray, kept: np.ndarray, jacobian: FloatArray,
    qdot: FloatArray, twists: FloatArray,
) -> None:
    """Write q̇ = T u (n,) and the TCP twists J q̇ (arms, 6) for the solution u."""
    if base[0] == BASE_NONE:
        qdot[:] = u
    else:
        expand_into(u, kept, base[0], base[1], base[3], q[base[2]], qdot)
    _twists_into(jacobian, qdot, twists)


@nb.njit(cache=True, nogil=True)
def _twists_into(jacobian: FloatArray, qdot: FloatArray, twists: FloatArray) -> None:
    """The TCP twists J q̇ (arms, 6) from the stacked Jacobian (6 arms, n)."""
    n = qdot.shape[0]
    for r in range(jacobian.shape[0]):
        s = 0.0
        for j in range(n):
            s += jacobian[r, j] * qdot[j]
        twists[r // 6, r % 6] = s


@nb.njit(cache=True, nogil=True)
def run_tick(table: np.ndarray, regularization: float, hold_tolerance: float) -> int:
    """The whole compiled tick on the buffers of a :class:`~vendemmia.control.compiled.
    tick_table.TickTable` (each looked up by its name): :func:`assemble_hierarchy`, then the
    solver's active-set check (:func:`vendemmia.hqp.compiled_check.certify_in_place`, ε and
    δ the solver's) and, when it settles every level, :func:`command_from_solution` into
    ``qdot_command`` and ``twists``.

    Returns:
        the rows of the hierarchy, or :func:`assemble_hierarchy`'s negative error code; the
        number of levels certified goes to the table's ``certified_out`` slot (fewer than
        the levels leaves the tick to the DAQP cascade, −1 is a bad box).
    """
    q = buffer(table, "q")
    kept = buffer(table, "kept")
    jacobian = buffer(table, "jacobian")
    rows = buffer(table, "rows")
    row_targets = buffer(table, "row_targets")
    box = buffer(table, "box")
    base = buffer(table, "base")
    table[scalar_slot("certified_out")] = 0
    m = assemble_hierarchy(
        q=q, model=table[scalar_slot("model")], data=table[scalar_slot("data")],
        qpos=buffer(table, "qpos"), qpos_index=buffer(table, "qpos_index"),
        jacobian_sites=buffer(table, "jacobian_sites"), jacobians=buffer(table, "jacobians"),
        dof_index=buffer(table, "dof_index"), site_xpos=buffer(table, "site_xpos"),
        site_xmat=buffer(table, "site_xmat"), tcp_sites=buffer(table, "tcp_sites"),
        head_site=table[scalar_slot("head_site")], wrenches=buffer(table, "wrenches"),
        qdot=buffer(table, "qdot"), previous_twists=buffer(table, "previous_twists"),
        hand_guided=buffer(table, "hand_guided"), targets=buffer(table, "targets"),
        gaze_target=buffer(table, "gaze_target"), gains=buffer(table, "gains"),
        limits=buffer(table, "limits"), nominal=buffer(table, "nominal"),
        pulled=buffer(table, "pulled"), posture_rows=buffer(table, "posture_rows"),
        scalars=buffer(table, "scalars"), base=base, kept=kept, jacobian=jacobian,
        q_rows=buffer(table, "q_rows"), rows=rows, row_targets=row_targets, box=box,
        poses=buffer(table, "poses"), relaxation=buffer(table, "relaxation"),
    )
    if m < 0:
        return m
    offsets = buffer(table, "offsets")
    offsets[offsets.shape[0] - 1] = m
    n_u = kept.shape[0]
    x_levels = buffer(table, "x_levels")
    done = certify_in_place(
        box[0, :n_u], box[1, :n_u], buffer(table, "box_lower"), buffer(table, "box_upper"),
        rows[:m], row_targets[:m], offsets, regularization, hold_tolerance,
        buffer(table, "guess"), x_levels, buffer(table, "norms2"),
    )
    if done == offsets.shape[0] - 1:
        command_from_solution(x_levels[done - 1], q, base, kept, jacobian,
                              buffer(table, "qdot_command"), buffer(table, "twists"))
    table[scalar_slot("certified_out")] = done
    return m
