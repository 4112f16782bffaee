"""The tools and the bunches' fates: grasp, cut, release, peduncles tearing, bunches at rest.

``BunchHandling`` keeps, for one built scene, what the grippers and scissors were commanded,
which bunch each gripper holds, which bunches are still on the vine, torn, harvested or
dropped, and appends the events of each (``world/state.py``'s kinds) to the world's list. The
rules are those of ``world/simulation.py``'s module docstring: a closing edge starts a grasp
(cut), decided by ``world/tool_rules.py`` once the tool has closed (≥ 90 % of its travel) or
failed after ``TOOL_CLOSE_TIMEOUT``; a cut or a tear frees the bunch; a free bunch at rest
(slower than ``settle_speed`` for ``settle_time``) is harvested in the crate, else dropped.

Positions are in the world frame (m) unless said to be in a TCP's frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

import mujoco
import numpy as np

from vendemmia.robot.farming_robot import ARMS, FINGER_TRAVEL, SCISSORS_TRAVEL
from vendemmia.validation import FloatArray
from vendemmia.world import mjcf
from vendemmia.world.config import WorldConfig
from vendemmia.world.ground_truth import peduncle_points
from vendemmia.world.operator import APPROACHING, GUIDING, SimulatedOperator
from vendemmia.world.scenario import SceneSpec
from vendemmia.world.state import (
    CUT_FAILED,
    CUT_OK,
    DROPPED,
    GRASP_FAILED,
    GRASP_OK,
    HARVESTED,
    OPERATOR,
    RELEASED,
    TORN,
    Event,
    RobotCommand,
)
from vendemmia.world.tool_rules import RACHIS, Verdict, cut_verdict, grasp_verdict

OPERATOR_ACTING = (APPROACHING, GUIDING)  # the operator's states that may push the tool
# Per tool: a failure's event kind, what the tool did, the part its rule looks at, and what
# none within reach means.
TOOL_FAILURES = MappingProxyType({
    "fingers": (GRASP_FAILED, "closed on nothing", "stem", "bunch"),
    "scissors": (CUT_FAILED, "cut air", "peduncle", "peduncle"),
})
GRIPPER_CLOSED = FINGER_TRAVEL
SCISSORS_CLOSED = SCISSORS_TRAVEL
_STEM_LABELS = ("ped0", "ped1", "ped2", RACHIS)
TOOL_CLOSE_TIMEOUT = 0.5  # s: a tool not closed by then is blocked (free, they close in 0.2 s)
_TOOL_REACH = 0.35  # m: bunches farther than this from a tool are not tested by its rules


class BunchHandling:
    """The tools of both arms and the fate of every bunch of one built scene (see the module
    docstring).

    Args:
        model, data: the scene's model and its live data (the welds' and stems' equality
            constraints are switched in them, the tools' controls written in ``data.ctrl``).
        spec: the scene the model was built from.
        config: the world's settings (the tools' tolerances, the breaking force, rest).
        operator: the simulated operator (it lets go of a bunch that leaves the vine).
        events: the world's event list, appended to.

    Attributes:
        held: arm → index of the bunch its gripper holds (None: nothing); ``held_view`` a
            read-only copy, replaced when ``held`` changes.
        attached: per bunch, whether it is still on the vine.
        harvested, dropped, torn: indices of the bunches at rest in the crate, at rest
            elsewhere (or torn), whose peduncle tore.
        wake: bodies to wake with a negligible force on the coming step (the world clears it).
        closing: whether a grasp or a cut waits for its tool to close.
        tcp, gripper_body: per arm, the TCP site's and the gripper body's ids.
        finger_q, scissors_q: per arm, the fingers' (two) and the scissors' qpos addresses.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, spec: SceneSpec,
                 config: WorldConfig, operator: SimulatedOperator,
                 events: list[Event]) -> None:
        m = model
        self._model = model
        self._data = data
        self._spec = spec
        self._config = config
        self._operator = operator
        self._events = events
        # Both fingers' servos, commanded alike.
        self._gripper_act = {a: [m.actuator(f"{a}_gripper").id, m.actuator(f"{a}_gripper_b").id]
                             for a in ARMS}
        self._scissors_act = {a: m.actuator(f"{a}_scissors").id for a in ARMS}
        self.finger_q = {a: [m.jnt_qposadr[m.joint(f"{a}_finger_{f}").id] for f in "ab"]
                         for a in ARMS}
        self.scissors_q = {a: m.jnt_qposadr[m.joint(f"{a}_scissors").id] for a in ARMS}
        self.tcp = {a: m.site(f"{a}_tcp").id for a in ARMS}
        self.gripper_body = {a: m.body(f"{a}_gripper").id for a in ARMS}
        self._stem_eq = [m.equality(f"{b.name}_stem").id for b in spec.bunches]
        self._bunch_body = [m.body(b.name).id for b in spec.bunches]

        self.attached = [True] * len(spec.bunches)
        self.held: dict[str, int | None] = {a: None for a in ARMS}
        self.held_view: Mapping[str, int | None] = MappingProxyType(dict(self.held))
        self._held_eq: dict[str, int | None] = {a: None for a in ARMS}
        self.harvested: set[int] = set()
        self.dropped: set[int] = set()
        self.torn: set[int] = set()
        # Per equality: the bunch whose stem it is (−1: a grasp weld), for the stems' pull.
        self._stem_of_eq = np.full(m.neq, -1, dtype=np.intp)
        self._stem_of_eq[self._stem_eq] = np.arange(len(self._stem_eq))
        self._rest_since: dict[int, float] = {}
        self._ctrl = data.ctrl
        self.gripper_cmd = {a: False for a in ARMS}
        self.scissors_cmd = {a: False for a in ARMS}
        self._grasp_pending = {a: False for a in ARMS}
        self._cut_pending = {a: False for a in ARMS}
        self.closing = False  # some grasp or cut pending
        self._closing_since: dict[tuple[str, str], float] = {}  # s, (arm, tool) → start
        self._blocked: set[tuple[str, str]] = set()  # (arm, tool) said to be blocked
        self.wake: set[int] = set()

    @property
    def time(self) -> float:
        """Simulation time (s)."""
        return float(self._data.time)

    # ------------------------------------------------------------------------------ commands

    def apply_command(self, command: RobotCommand) -> None:
        """Gripper and scissors flags changed: edges start grasps/cuts, opening releases."""
        ctrl = self._ctrl
        for arm in ARMS:
            close_g = command.gripper_closed[arm]
            if close_g and not self.gripper_cmd[arm]:
                self._grasp_pending[arm] = True
                self._closing_since[arm, "fingers"] = float(self._data.time)
                self._blocked.discard((arm, "fingers"))
            if not close_g and self.gripper_cmd[arm]:
                self._grasp_pending[arm] = False
                self._release(arm)
            self.gripper_cmd[arm] = close_g
            ctrl[self._gripper_act[arm]] = GRIPPER_CLOSED if close_g else 0.0  # (both)
            close_s = command.scissors_closed[arm]
            if close_s and not self.scissors_cmd[arm]:
                self._cut_pending[arm] = True
                self._closing_since[arm, "scissors"] = float(self._data.time)
                self._blocked.discard((arm, "scissors"))
            if not close_s:
                self._cut_pending[arm] = False
            self.scissors_cmd[arm] = close_s
            ctrl[self._scissors_act[arm]] = SCISSORS_CLOSED if close_s else 0.0
        self.closing = self._any_tool_pending()

    def finish_closing(self) -> None:
        """A grasp or a cut waits for its tool to close: decide those whose tool has."""
        for arm in ARMS:
            if self._grasp_pending[arm] and self._closed(arm, "fingers"):
                self._grasp_pending[arm] = False
                self._try_grasp(arm)
            if self._cut_pending[arm] and self._closed(arm, "scissors"):
                self._cut_pending[arm] = False
                self._try_cut(arm)
        self.closing = self._any_tool_pending()

    def _closed(self, arm: str, tool: str) -> bool:
        """Whether ``arm``'s closing ``tool`` ("fingers" or "scissors") has closed (then its
        rule decides). One that could not close in ``TOOL_CLOSE_TIMEOUT`` is blocked by
        something too big or too hard between its jaws, and says so once; it stays commanded
        closed, and if what blocked it slips away it closes on what is then between its
        jaws (its rule decides then, as for any closing)."""
        if tool == "fingers":  # the least-closed finger: one held off holds the jaws open
            travel = float(self._data.qpos[self.finger_q[arm]].min()) / GRIPPER_CLOSED
            kind = GRASP_FAILED
        else:
            travel, kind = self._data.qpos[self.scissors_q[arm]] / SCISSORS_CLOSED, CUT_FAILED
        if travel >= 0.9:
            return True
        if ((arm, tool) not in self._blocked
                and self._data.time - self._closing_since[arm, tool] > TOOL_CLOSE_TIMEOUT):
            self._blocked.add((arm, tool))
            self._events.append(Event(self.time, kind, f"{arm} {tool} blocked at "
                                      f"{travel:.0%} of their travel after "
                                      f"{TOOL_CLOSE_TIMEOUT:.1f} s (something between them "
                                      "stops them)", arm=arm))
        return False

    def _any_tool_pending(self) -> bool:
        return any(self._grasp_pending.values()) or any(self._cut_pending.values())

    # ------------------------------------------------------------------------------ grasp/cut

    def _stem_in_tcp(self, arm: str, index: int
                     ) -> tuple[FloatArray, tuple[str, ...], FloatArray]:
        """Bunch ``index``'s stem in ``arm``'s TCP frame: the polyline from the cane down the
        peduncle and the rachis (k, 3), each segment's label, and the peduncle–rachis
        junction."""
        d = self._data
        b = self._spec.bunches[index]
        body = self._bunch_body[index]
        top = d.xpos[body]
        down = -d.xmat[body].reshape(3, 3)[:, 2]
        world = np.vstack([peduncle_points(self._model, d, b.name),
                           top + mjcf.RACHIS_LENGTH_FRACTION * b.rachis_length * down])
        site = self.tcp[arm]
        origin, rot = d.site_xpos[site], d.site_xmat[site].reshape(3, 3)
        local = (world - origin) @ rot
        return local, _STEM_LABELS, local[-2]

    def _berries_in_tcp(self, arm: str, index: int) -> tuple[FloatArray, FloatArray]:
        d = self._data
        b = self._spec.bunches[index]
        body = self._bunch_body[index]
        world = d.xpos[body] + b.berry_positions @ d.xmat[body].reshape(3, 3).T
        site = self.tcp[arm]
        return (world - d.site_xpos[site]) @ d.site_xmat[site].reshape(3, 3), b.berry_radii

    def _near_tool(self, arm: str, candidates: list[int]) -> list[int]:
        tcp = self._data.site_xpos[self.tcp[arm]]
        return [i for i in candidates
                if np.linalg.norm(self._data.xpos[self._bunch_body[i]] - tcp)
                <= _TOOL_REACH + self._spec.bunches[i].peduncle_length]

    def _set_held(self, arm: str, bunch: int | None) -> None:
        self.held[arm] = bunch
        self.held_view = MappingProxyType(dict(self.held))  # the states' read-only copy

    @staticmethod
    def _best(verdicts: list[tuple[int, Verdict]]) -> tuple[int, Verdict] | None:
        for item in verdicts:
            if item[1].ok:
                return item
        return min(verdicts, key=lambda item: item[1].badness) if verdicts else None

    def _try_grasp(self, arm: str) -> None:
        if self.held[arm] is not None:
            return
        cfg = self._config
        held = set(self.held.values())
        candidates = self._near_tool(arm, [i for i in range(len(self._spec.bunches))
                                           if i not in held and i not in self.harvested])
        verdicts = []
        for i in candidates:
            points, labels, junction = self._stem_in_tcp(arm, i)
            berries, radii = self._berries_in_tcp(arm, i)
            verdicts.append((i, grasp_verdict(points, labels, junction, berries, radii,
                                              cfg.grasp_tolerance, cfg.grasp_angle_tolerance)))
        best = self._passing(arm, "fingers", verdicts)
        if best is None:
            return
        index, verdict = best
        name = self._spec.bunches[index].name
        what = verdict.segment
        eq_name = f"{arm}_grasp_{name}" if what == RACHIS else f"{arm}_grasp_{name}_{what}"
        body2 = (self._bunch_body[index] if what == RACHIS
                 else self._model.body(f"{name}_{what}").id)
        eq = self._model.equality(eq_name).id
        self._activate_weld(eq, self.gripper_body[arm], body2)
        self._set_held(arm, index)
        self._held_eq[arm] = eq
        self.wake.add(self._bunch_body[index])
        self._rest_since.pop(index, None)
        self._events.append(Event(self.time, GRASP_OK, f"{arm} holds {name} by {what}",
                                  arm=arm, bunch=index))

    def _passing(self, arm: str, tool: str, verdicts: list[tuple[int, Verdict]]
                 ) -> tuple[int, Verdict] | None:
        """The bunch and verdict that let ``tool`` ("fingers" or "scissors") act, or None
        after recording why none does (the nearest miss, by how much), unless that closing
        already said it was blocked (one failure event per closing)."""
        best = self._best(verdicts)
        if best is not None and best[1].ok:
            return best
        kind, failure, part, nothing = TOOL_FAILURES[tool]
        if (arm, tool) not in self._blocked:
            if best is None:
                detail, bunch = f"{arm} {failure} (no {nothing} within reach)", None
            else:
                name = self._spec.bunches[best[0]].name
                detail, bunch = f"{arm} {failure}: {name}'s {part} {best[1].reason}", best[0]
            self._events.append(Event(self.time, kind, detail, arm=arm, bunch=bunch))
        return None

    def _activate_weld(self, eq: int, body1: int, body2: int) -> None:
        """Activate weld ``eq`` holding body2 where it is now relative to body1."""
        d = self._data
        p1, r1 = d.xpos[body1], d.xmat[body1].reshape(3, 3)
        p2, r2 = d.xpos[body2], d.xmat[body2].reshape(3, 3)
        # eq_data: anchor (3, in body2's frame), relpose: body1 in body2's frame? MuJoCo's weld
        # uses (pos, quat) of body2 relative to body1 ... measured: the frame of body1 as
        # seen from body2 makes the constraint violation zero (checked in the tests).
        rel_pos = r1.T @ (p2 - p1)
        rel_rot = r1.T @ r2
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rel_rot.ravel())
        self._model.eq_data[eq, 0:3] = 0.0
        self._model.eq_data[eq, 3:6] = rel_pos
        self._model.eq_data[eq, 6:10] = quat
        self._model.eq_data[eq, 10] = 1.0
        d.eq_active[eq] = 1

    def _release(self, arm: str) -> None:
        index = self.held[arm]
        if index is None:
            return
        eq = self._held_eq[arm]
        if eq is not None:
            self._data.eq_active[eq] = 0
        self._set_held(arm, None)
        self._held_eq[arm] = None
        self.wake.add(self._bunch_body[index])
        self._events.append(Event(self.time, RELEASED,
                                  f"{arm} released {self._spec.bunches[index].name}",
                                  arm=arm, bunch=index))

    def _try_cut(self, arm: str) -> None:
        cfg = self._config
        candidates = self._near_tool(arm, [i for i, on in enumerate(self.attached) if on])
        verdicts = []
        for i in candidates:
            points, labels, _ = self._stem_in_tcp(arm, i)
            verdicts.append((i, cut_verdict(points, labels, cfg.cut_tolerance,
                                            cfg.cut_angle_tolerance)))
        best = self._passing(arm, "scissors", verdicts)
        if best is None:
            return
        index, verdict = best
        name = self._spec.bunches[index].name
        self._free(index)
        self._events.append(Event(self.time, CUT_OK,
                                  f"{arm} cut {name} ({verdict.segment})", arm=arm,
                                  bunch=index))

    # ------------------------------------------------------------------------------ stems

    def _free(self, index: int) -> None:
        """Bunch ``index`` leaves the vine (cut or torn); an operator guiding the tool to it
        lets go (there is no stem left to guide to)."""
        self._data.eq_active[self._stem_eq[index]] = 0
        self.attached[index] = False
        self.wake.add(self._bunch_body[index])
        self._rest_since.pop(index, None)
        operator = self._operator.status
        if operator.bunch == index and operator.state in OPERATOR_ACTING:
            self._operator.cancel()
            self._events.append(Event(self.time, OPERATOR, f"operator lets go: "
                                      f"{self._spec.bunches[index].name} left the vine",
                                      arm=operator.arm, bunch=index))

    def pulling(self) -> bool:
        """Whether something may pull on a peduncle: a held bunch still on the vine, or a
        contact somewhere (an arm pushing a bunch)."""
        if self._data.ncon > 0:
            return True
        return any(h is not None and self.attached[h] for h in self.held.values())

    def check_stems(self) -> None:
        """Tear every peduncle pulled beyond ``break_force``: the pull is the force of its
        ``connect`` to the cane (the constraint's three rows, world frame)."""
        d = self._data
        ne = int(d.ne)
        if ne == 0:
            return
        stems = self._stem_of_eq[d.efc_id[:ne]]
        rows = stems >= 0
        if not rows.any():
            return
        force = d.efc_force[:ne][rows]
        pull = np.sqrt(np.bincount(stems[rows], weights=force * force,
                                   minlength=len(self._stem_eq)))
        for index in np.flatnonzero(pull > self._config.break_force):
            index = int(index)
            if not self.attached[index]:
                continue
            self._free(index)
            self.torn.add(index)
            self._events.append(Event(
                self.time, TORN, f"{self._spec.bunches[index].name}'s peduncle tore: pulled "
                f"with {pull[index]:.0f} N (it breaks at {self._config.break_force:.0f} N); "
                "the bunch is damaged", bunch=index))

    # ------------------------------------------------------------------------------ at rest

    def check_free_bunches(self) -> None:
        """Count every free bunch not held that has come to rest: harvested in the crate,
        else (or torn) dropped; once each."""
        if all(self.attached):  # nothing has been cut: nothing can fall (most steps)
            return
        d = self._data
        held = set(v for v in self.held.values() if v is not None)
        for i, attached in enumerate(self.attached):
            if attached or i in held or i in self.harvested or i in self.dropped:
                continue
            body = self._bunch_body[i]
            adr = self._model.body_dofadr[body]  # the free joint: linear velocity first
            speed = float(np.linalg.norm(d.qvel[adr:adr + 3]))
            if speed > self._config.settle_speed:
                self._rest_since.pop(i, None)
                continue
            since = self._rest_since.setdefault(i, self.time)
            if self.time - since < self._config.settle_time:
                continue
            center = d.xipos[body]  # the berries' centre of mass (the body's origin is the
            name = self._spec.bunches[i].name  # rachis top, above the rim in a deep crate)
            if i not in self.torn and self._spec.container.contains(center):
                self.harvested.add(i)
                self._events.append(Event(self.time, HARVESTED, f"{name} is in the crate",
                                          bunch=i))
            else:
                self.dropped.add(i)
                where = "in the crate" if self._spec.container.contains(center) else \
                    "outside the crate"
                torn = " torn (damaged, not harvested)" if i in self.torn else ""
                self._events.append(Event(self.time, DROPPED,
                                          f"{name}{torn} came to rest {where} at "
                                          f"{np.round(center, 2).tolist()}", bunch=i))
