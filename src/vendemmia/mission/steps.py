"""What each state of the harvest machine does at a tick (one method per state of
:data:`vendemmia.mission.machine.STATES`), and the triggers it fires.

A step reads what the robot senses (the harvest's processed wrenches and TCP poses, the tool
openings, camera frames through perception) and sets what the loop sends: the working arm's
trajectory, the tools, the gaze. Times are simulated seconds.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from vendemmia.geometry import quat_to_matrix
from vendemmia.mission import plan
from vendemmia.mission.records import Attempt, PerceptionShot
from vendemmia.mission.release import ReleaseDetector
from vendemmia.perception.types import BunchPerception, BunchStatus, PerceptionResult
from vendemmia.robot.kinematics import Pose
from vendemmia.robot.tool import horizontal_approach
from vendemmia.world.state import WorldState

if TYPE_CHECKING:
    from vendemmia.mission.harvest import Harvest

# m: the points the head looks at, one after the other, to scan the row in front
ROW_GAZES = (np.array([0.8, -0.3, 1.2]), np.array([0.8, 0.0, 1.2]), np.array([0.8, 0.3, 1.2]))
SAME_BUNCH = 0.08  # m between perceived centres taken for the same bunch
HEAD_STILL = 0.02  # rad/s: the head is still enough for a frame
# The fingers' closure (0 open, 1 at the servo's closed end) from which the gripper counts as
# closed on a stem: a hanging stem gives way and lets them close to 90–120 %; a cane or the
# berries stop them short (30–85 %), where the fingers hold nothing and a cut would drop it.
STEM_CLOSURE = 0.9
LOAD_LOST_TIME = 0.5  # s without the bunch's load before it counts as lost
# N of force change, held for STEM_HOLDS_TIME s, while the bunch is drawn out that means the
# stem still holds it (a stem tears at about 80 N: see world/tool_rules.py; a brush against a
# cane or the blades opening give shorter spikes)
STEM_HOLDS_FORCE = 25.0
STEM_HOLDS_TIME = 0.2
HANDOVER_SPEED = 0.002  # m/s: the TCP at rest enough to hand the arm to the operator
HANDOVER_WAIT = 2.0  # s at most spent bringing it to rest
HANDOVER_OFFSET = 0.005  # m from its hold pose the arm may be pushed before it holds anew
# Of the weight taken by the hold check, the share (sideways over vertical) beyond which it
# leans: a bunch held by its stem hangs from the fingers (≤ 0.2 seen); closed fingers pushing
# it up through a contact in front of them took 4.3 N leaning 0.7
HOLD_LEAN = 0.5
GRASP_SLACK = 0.01  # m: the open fingers' room around a stem, beyond the arrival tolerance
IDLE_ARM_CLEARANCE = 0.15  # m a bunch carried across the idle arm passes above its TCP
# m the observation pose (carried with the torso) may move before the retreat re-plans to it,
# for RETARGET_TIME s (the torso turns back to the row within a few): past that the goal
# stays, so an arm whose base and torso carry its goal away as they help it reach stops
# chasing it (seen: the base backing 0.6 m and turning 0.7 rad over 85 s)
RETARGET_DISTANCE = 0.02
RETARGET_TIME = 8.0
CARRY_REPLANS = 2  # re-plans toward the place pose after its goal failed, before stopping
# of the speeds, for a re-plan toward the place pose: an arm far from the container lags,
# and slower the base and torso have time to turn and bring it over
REPLAN_SPEED_SCALE = 0.5
# m from the container's walls to the TCP over it: a held bunch's half-width (the world's:
# 4–9 cm; let go nearer a wall, it lands on the rim and bounces out)
BUNCH_HALF_WIDTH = 0.08


class Steps:
    """The state handlers of one harvest (see the module docstring)."""

    def __init__(self, harvest: Harvest) -> None:
        self.h = harvest
        self.arm: str | None = None
        self.attempt: Attempt | None = None
        self.head: PerceptionResult | None = None
        self.target: BunchPerception | None = None
        self.grasp: Pose | None = None
        self.release = ReleaseDetector(harvest.config.release)
        self.cut_wrench = np.zeros(3)  # N, the wrist's force when the cut was judged done
        self._let_go_pose: Pose | None = None  # the TCP at the operator's last push
        self._loaded_at = 0.0  # s, when the carried bunch's load was last felt
        self._pulled_since: float | None = None  # s, since when the lift pulls hard
        self._carry_replans = 0  # re-plans toward the current carry goal
        self._force_before = np.zeros(3)  # N, the wrist's force before the hold check
        self._settled_at: float | None = None  # s, when the hold check's raise arrived
        self._carry_goals: list[Pose] = []
        self._goal: Pose | None = None  # the current state's goal, planned on entering
        self._entered = ""
        self._stiffness = float(np.min(harvest.controller.config.gains.stiffness[:3]))  # N/m
        self._handlers = {name: getattr(self, f"_{name}") for name in harvest.machine.states}

    # ------------------------------------------------------------------ machinery

    def run(self, state: WorldState) -> None:
        """Run the current state's handler once."""
        name = self.h.machine.state
        entering = name != self._entered
        self._entered = name
        self._handlers[name](state, entering)

    def fire(self, trigger: str, reason: str) -> None:
        """Take a transition of the machine, and tell the observers."""
        record = self.h.machine.fire(trigger, self.h.time, reason)
        if self.h.observers.on_transition is not None:
            self.h.observers.on_transition(record)

    def safe_stop(self, reason: str) -> None:
        """Stop: zero velocity from now on (the loop ends), with ``reason``."""
        self.h.motion.clear()
        self.h.stop_reason = reason
        self._end_attempt("failed", f"safe stop: {reason}")
        self.fire("safe_stop", reason)

    def _in_state(self) -> float:
        return self.h.time - self.h.machine.entered_at

    def _move(self, goal: Pose, entering: bool, slack: float = 0.0,
              transport: bool = False) -> str | None:
        """Follow a segment to ``goal`` (at the transport speeds with ``transport``): None
        while moving, ``"arrived"`` or ``"goal_failed"`` (with the reason in
        ``self.failure``); held off the goal past the time-out, within ``slack`` (m) more
        than the arrival tolerance still arrives."""
        h, s = self.h, self.h.config.harvest
        if entering:
            h.motion.plan_from(self.arm, h.tcp_pose(self.arm), goal, h.time,
                               transport=transport)
            return None
        tcp = h.tcp_position(self.arm)
        error = math.dist(tcp, h.motion.position(h.time))
        if error > s.tracking_error:
            self.failure = f"tracking error {error * 100:.1f} cm"
            return "goal_failed"
        if h.motion.arrived(h.time):
            final = math.dist(tcp, goal.position)
            # The admittance gives way to a steady load by f/K_P (Eq. 15 at rest).
            give = float(np.linalg.norm(h.wrench(self.arm)[:3])) / self._stiffness
            if final <= s.arrive_tolerance + give:
                return "arrived"
            if h.time - h.motion.end_time > s.goal_timeout:
                if final <= s.arrive_tolerance + give + slack:
                    return "arrived"
                self.failure = f"goal not reached: {final * 100:.1f} cm off after the timeout"
                return "goal_failed"
        return None

    def _look(self, camera: str) -> PerceptionResult:
        h = self.h
        frame = h.faults.frame(h.sim.render(camera))
        result = h.perception.perceive(frame)
        shot = PerceptionShot(h.time, frame, result,
                              None if self.attempt is None else self.attempt.number)
        h.observers.shots.append(shot)
        if h.observers.on_perception is not None:
            h.observers.on_perception(shot)
        return result

    def _attempted(self, centroid: np.ndarray) -> bool:
        return any(float(np.linalg.norm(a.centroid - centroid)) < SAME_BUNCH
                   for a in self.h.attempts)

    def _end_attempt(self, outcome: str, reason: str) -> None:
        if self.attempt is not None and self.attempt.ended_at is None:
            self.attempt.outcome, self.attempt.reason = outcome, reason
            self.attempt.ended_at = self.h.time

    def _arm_for(self, centroid: np.ndarray) -> str:
        """The arm on the bunch's side of the robot (y > 0: left)."""
        names = self.h.arms
        side = "left" if centroid[1] > 0 else "right"
        return side if side in names else names[0]

    # ------------------------------------------------------------------ perception states

    def _head_scan(self, state: WorldState, entering: bool) -> None:
        """Look along the row from each of :data:`ROW_GAZES`, fuse the views, choose the
        nearest bunch not attempted yet."""
        h = self.h
        if entering:
            self.arm = None
            self._scan = []
            self._scan_since = h.time
            h.gaze = ROW_GAZES[0].copy()
        still = float(np.max(np.abs(state.qdot[-2:]))) <= HEAD_STILL
        waited = h.time - self._scan_since
        if waited < h.config.harvest.settle_time or (not still and waited < 3.0):
            return
        self._scan.append(self._look("head_camera"))
        if len(self._scan) < len(ROW_GAZES):
            h.gaze = ROW_GAZES[len(self._scan)].copy()
            self._scan_since = h.time
            return
        self.head = h.perception.fuse(self._scan)
        self._choose(self.head)

    def _choose(self, seen: PerceptionResult) -> None:
        h = self.h
        fresh = [b for b in seen.bunches if not self._attempted(b.bunch.centroid)]
        if not fresh or len(h.attempts) >= h.config.harvest.max_bunches:
            self.fire("nothing_left", f"{len(seen.bunches)} bunches seen, "
                      f"{len(seen.bunches) - len(fresh)} already attempted")
            return
        for bunch in fresh:
            centroid = np.asarray(bunch.bunch.centroid, dtype=float)
            arm = self._reaching_arm(bunch, centroid)
            self.attempt = Attempt(len(h.attempts) + 1, arm or self._arm_for(centroid),
                                   centroid, h.time)
            h.attempts.append(self.attempt)
            if arm is not None:
                break
            self._end_attempt("failed", "out of reach of both arms (no joint solution for "
                              "its cut pose)")
        else:
            self.fire("nothing_left", f"{len(seen.bunches)} bunches seen, none of the new "
                      "ones within reach")
            return
        self.target, self.arm = bunch, arm
        h.gaze = centroid
        if self.target.status is BunchStatus.CUT_POINT:
            self._aim(self.target.cut_point.position, "head")
            self.fire("cut_point", f"head camera: cut point with score "
                      f"{self.target.cut_point.score:.2f}")
        else:
            self.fire("peduncle_predicted", "head camera: peduncle not seen "
                      f"({self.target.status.value})")

    def _reaching_arm(self, bunch: BunchPerception, centroid: np.ndarray) -> str | None:
        """The arm that reaches the bunch's cut pose (perceived, or predicted), the one on its
        side first; None if neither does (joint limits, from the current posture)."""
        h = self.h
        point = np.asarray(bunch.cut_point.position if bunch.cut_point is not None
                           else bunch.predicted.cut_point, dtype=float)
        base = np.array([*h.state.q[:2], point[2]])
        pose = plan.grasp_pose(point, horizontal_approach(point, base))
        side = self._arm_for(centroid)
        for arm in (side, *(a for a in h.arms if a != side)):
            if h.reaches(arm, pose):
                return arm
        return None

    def _aim(self, cut_point: np.ndarray, source: str) -> None:
        h = self.h
        point = np.asarray(cut_point, dtype=float)
        base = np.array([*h.state.q[:2], point[2]])  # the approach: from the robot's base
        self.grasp = self._down_the_stem(plan.grasp_pose(point, horizontal_approach(point, base)))
        faults = h.config.faults
        if self.attempt.cut_attempts < faults.cut_miss_count:  # an injected miss
            self.grasp = plan.pre_grasp_pose(self.grasp, faults.cut_miss)
        self.attempt.cut_point, self.attempt.cut_source = point, source

    def _down_the_stem(self, pose: Pose) -> Pose:
        """``pose`` moved down the stem by the cane clearance, as far as the bunch's top (seen
        by the head camera) leaves room for the fingers above its berries."""
        s = self.h.config.harvest
        drop = plan.stem_drop(pose, self.target.bunch.top, s.cane_clearance, s.berry_clearance)
        return plan.down_the_stem(pose, drop)

    def _move_to_view(self, state: WorldState, entering: bool) -> None:
        h = self.h
        if entering:
            seen_from = self.head.views[-1].camera_to_world[:3, 3]
            view = h.viewpoints.choose(self.target, state.q, seen_from)
            if view is None:
                self.fire("goal_failed", "no arm reaches a wrist viewpoint")
                return
            self.arm = self.attempt.arm = view.arm
            self.view_goal = Pose(view.tcp_position, quat_to_matrix(view.tcp_orientation))
        result = self._move(self.view_goal, entering)
        if result is not None:
            self.fire(result, self.failure if result == "goal_failed" else "at the viewpoint")

    def _wrist_scan(self, state: WorldState, entering: bool) -> None:
        h = self.h
        if self._in_state() < h.config.harvest.settle_time:
            return
        wrist = self._look(f"{self.arm}_wrist_camera")
        fused = h.perception.fuse([r for r in (self.head, wrist) if r is not None])
        centroid = self.attempt.centroid
        match = min(fused.bunches, default=None,
                    key=lambda b: float(np.linalg.norm(b.bunch.centroid - centroid)))
        if (match is not None and match.status is BunchStatus.CUT_POINT
                and float(np.linalg.norm(match.bunch.centroid - centroid)) < SAME_BUNCH):
            self._aim(match.cut_point.position, "wrist")
            self.fire("cut_point", f"wrist camera: cut point with score "
                      f"{match.cut_point.score:.2f}")
        else:
            status = "bunch not found" if match is None else match.status.value
            self.fire("no_cut_point", f"wrist camera: no confident cut point ({status})")

    # ------------------------------------------------------------------ the operator

    def _ask_help(self, state: WorldState, entering: bool) -> None:
        """Ask by speech, once the arm has come to rest (handed over while moving, the
        switch to hand-guiding would drop the trajectory's acceleration at once)."""
        h = self.h
        if entering:
            self.grippers_open()
        # Hold where the arm is (a goal it failed to reach would pull it on), again whenever
        # a load has pushed it HANDOVER_OFFSET away: the admittance's spring, stretched at the
        # switch, would vanish at once (a step of Ts·K_P·e/K_M in the TCP's velocity).
        here = h.tcp_pose(self.arm)
        if entering or math.dist(here.position, h.motion.position(h.time)) > HANDOVER_OFFSET:
            h.motion.plan_from(self.arm, here, here, h.time)
        speed = float(np.linalg.norm(h.last_twists[h.arms.index(self.arm), :3]))
        if speed > HANDOVER_SPEED and self._in_state() < HANDOVER_WAIT:
            return
        limit = h.config.harvest.max_help_requests
        if self.attempt.help_requests >= limit:
            requests = "request" if limit == 1 else "requests"
            self._end_attempt("failed", f"still not harvested after {limit} {requests} for help")
            self.fire("gave_up", self.attempt.reason)
            return
        text = (f"I cannot find where to cut this bunch. Please take my {self.arm} hand "
                "and guide it to the stem.")
        h.speaker.say(text, h.time)
        if h.observers.on_speech is not None:
            h.observers.on_speech(h.time, text)
        point = self.attempt.cut_point if self.attempt.cut_point is not None \
            else np.asarray(self.target.predicted.cut_point, dtype=float)
        bunch = h.sim.bunch_near(point)  # the operator sees which bunch the robot means
        if bunch is not None:
            h.sim.request_help(self.arm, bunch)
        self.attempt.help_requests += 1
        self.release.reset()
        self.fire("asked", "spoken request for help")

    def _hand_guiding(self, state: WorldState, entering: bool) -> None:
        h = self.h
        if entering:
            h.motion.clear()  # the operator leads: no trajectory for this arm
        self.attempt.hand_guiding_s += h.sim.dt
        released = self.release.update(h.time, h.wrench(self.arm))
        if entering or self.release.pushing:
            # the pose of the operator's last push: where it left the tool (a cane may
            # push the free arm after; a gentle operator's push stays below 3 N throughout)
            self._let_go_pose = h.tcp_pose(self.arm)
        if released:
            pose = self._let_go_pose
            self.grasp = pose  # the operator chose where the fingers go
            self.attempt.cut_point, self.attempt.cut_source = pose.position, "operator"
            self.fire("released", "operator let go: ‖f‖ ≤ "
                      f"{h.config.release.force_threshold:g} N and ‖τ‖ ≤ "
                      f"{h.config.release.torque_threshold:g} N·m for "
                      f"{h.config.release.hold_time:g} s")
        elif self._in_state() > h.config.harvest.patience:
            what = "let go" if self.release.armed else "come"
            self._end_attempt("failed", f"the operator did not {what} within "
                              f"{h.config.harvest.patience:g} s")
            self.fire("patience_expired", self.attempt.reason)

    # ------------------------------------------------------------------ the harvest

    def _pre_grasp(self, state: WorldState, entering: bool) -> None:
        if entering:
            distance = self.h.config.harvest.pre_grasp_distance
            self._goal = plan.pre_grasp_pose(self.grasp, distance)
        result = self._move(self._goal, entering)
        if result is not None:
            self.fire(result, self.failure if result == "goal_failed" else "at pre-grasp")

    def _grasp(self, state: WorldState, entering: bool) -> None:
        # Held a little off the cut pose (a shoot pressing on the gripper), the stem may still
        # lie between the open fingers: close them and let them tell.
        result = self._move(self.grasp, entering, slack=GRASP_SLACK)
        if result is not None:
            self.fire(result, self.failure if result == "goal_failed" else "at the cut pose")

    def _close_gripper(self, state: WorldState, entering: bool) -> None:
        """Close the fingers; stopped short of a stem's closure, they are on something
        thicker (a cane, berries) and the blades stay open: cutting now would drop the
        bunch."""
        h = self.h
        if entering:
            h.gaze = self.grasp.position.copy()
            self.grippers_open()
            h.grippers[self.arm] = True
        if self._in_state() < h.config.harvest.gripper_close_time:
            return
        closure = float(state.gripper[self.arm])  # 0 open, 1 closed
        if closure >= STEM_CLOSURE:
            self.fire("closed", f"gripper {closure:.0%} closed: raise it, feel the weight")
            return
        self.attempt.cut_attempts += 1
        self._cut_failed(f"the fingers stopped at {closure:.0%} of their travel: "
                         "something thicker than a stem is between them")

    def _check_hold(self, state: WorldState, entering: bool) -> None:
        """Raise the closed fingers by ``hold_check_lift``: holding the stem, they take the
        bunch's weight off it, and it hangs straight down from them; closed beside it (a
        berry, a leaf between the jaws) they raise nothing, or push part of the bunch up
        through a contact, a force that leans (more than HOLD_LEAN of it sideways). A cut
        then would drop the bunch."""
        h, s = self.h, self.h.config.harvest
        if entering:
            self._force_before = np.array(h.wrench(self.arm)[:3], dtype=float)
            here = h.tcp_pose(self.arm)
            self._goal = Pose(here.position + np.array([0.0, 0.0, s.hold_check_lift]),
                              here.rotation)
            self._settled_at = None
        if self._settled_at is None:
            # Held short of the raise (a stem pulled taut, an arm at its limit) the weight
            # tells as well: weigh where it is.
            if self._move(self._goal, entering) is not None:
                self._settled_at = h.time
            return
        if h.time - self._settled_at < s.settle_time:
            return
        change = np.asarray(h.wrench(self.arm)[:3], dtype=float) - self._force_before
        gained, sideways = float(change[2]), float(np.linalg.norm(change[:2]))
        if gained >= s.hold_check_load and sideways <= HOLD_LEAN * gained:
            self.fire("holding", f"raised {s.hold_check_lift * 100:.1f} cm: the wrist "
                      f"took {gained:.1f} N of the bunch's weight")
            return
        self.attempt.cut_attempts += 1
        lean = f", leaning {sideways:.1f} N sideways" if gained > 0.0 else ""
        self._cut_failed(f"raised {s.hold_check_lift * 100:.1f} cm, the wrist took "
                         f"{gained:.1f} N{lean}: the fingers hold no stem")

    def _cut(self, state: WorldState, entering: bool) -> None:
        """Close the blades. Whether the bunch came free is told out of the canopy (see
        :meth:`_lift`): here a cane pressing on the gripper, or the fingers carrying part of
        the bunch before the cut, blur what the wrist feels."""
        h, s = self.h, self.h.config.harvest
        if entering:
            h.scissors[self.arm] = True
            self.attempt.cut_attempts += 1
        if self._in_state() >= s.scissors_close_time + s.settle_time:
            h.scissors[self.arm] = False
            self.cut_wrench = np.array(h.wrench(self.arm)[:3], dtype=float)
            self.fire("cut_made", "blades closed: draw the bunch out")

    def _cut_failed(self, reason: str) -> None:
        """Open the tools; look again while retries are left, else ask for help (out of the
        canopy: a failed grasp backs off first, a failed cut has drawn the tool out)."""
        self.grippers_open()
        if self._retry_left():
            self.fire("cut_failed", reason + ": look again")
        else:
            cuts = self.attempt.cut_attempts
            self.fire("cut_failed_again", reason + f" after {cuts} cut{'s' if cuts > 1 else ''}")

    def _retry_left(self) -> bool:
        """Whether the attempt may still look again after a failed cut."""
        return self.attempt.cut_attempts <= self.h.config.harvest.cut_retries

    def _back_off(self, state: WorldState, entering: bool) -> None:
        """Back out along the approach: to look again, or, with no retry left, to hand the
        arm over out of the canopy (a cane caught between the open fingers stays there if
        the operator starts from the failed grasp)."""
        if entering:
            distance = self.h.config.harvest.pre_grasp_distance
            self._goal = plan.pre_grasp_pose(self.grasp, distance)
        result = self._move(self._goal, entering)
        if result == "arrived" and not self._retry_left():
            self.fire("help_needed", "backed off: no retry left")
        elif result is not None:
            self.fire(result, self.failure if result == "goal_failed" else "backed off")

    def _carrying(self) -> bool:
        """Whether the bunch's load is on the wrist, or has been within LOAD_LOST_TIME. The
        load is gone when the wrist reads next to nothing on every axis: a bunch brushing past
        something, or the gripper pressed against a cane, is not lost."""
        force = self.h.wrench(self.arm)[:3]
        if (float(force[2]) >= 0.5 * self.h.config.harvest.payload_threshold
                or float(np.linalg.norm(force)) >= self.h.config.harvest.payload_threshold):
            self._loaded_at = self.h.time
        return self.h.time - self._loaded_at < LOAD_LOST_TIME

    def _lift(self, state: WorldState, entering: bool) -> None:
        """Draw the bunch straight back out of the canopy along the approach, then raise it
        (raising it first would bring the gripper up against the cane the bunch hung from).

        A pull that stays high while it is drawn back means the stem was not cut; out of the
        canopy, its weight on the wrist (the processed wrench has the gripper's own removed:
        a free wrist reads about 0) tells that the fingers hold it."""
        h, s = self.h, self.h.config.harvest
        if entering:
            self._pulled_since = None
            self._carry_goals = [plan.pre_grasp_pose(self.grasp, s.draw_back_distance),
                                 plan.lift_pose(self.grasp, s.draw_back_distance,
                                                s.lift_height)]
        if len(self._carry_goals) == 1:  # drawn out, held: raise it
            if self._carry_through(entering):
                self.fire("arrived", "drawn out of the canopy")
            return
        if self._stem_holds():
            return
        result = self._move(self._carry_goals[0], entering)
        if result is None:
            return
        load = float(h.wrench(self.arm)[2])
        if load < s.payload_threshold:
            self._cut_failed(f"no load once drawn out ({load:.2f} N): the fingers hold "
                             "nothing")
            return
        self._carry_goals.pop(0)
        self._loaded_at = h.time
        self._carry_through(True)

    def _stem_holds(self) -> bool:
        """True (and the cut failed) once the pull against the draw-back stayed above
        STEM_HOLDS_FORCE for STEM_HOLDS_TIME."""
        pull = float(np.linalg.norm(self.h.wrench(self.arm)[:3] - self.cut_wrench))
        if pull <= STEM_HOLDS_FORCE:
            self._pulled_since = None
        elif self._pulled_since is None:
            self._pulled_since = self.h.time
        elif self.h.time - self._pulled_since >= STEM_HOLDS_TIME:
            self._cut_failed(f"the stem still holds the bunch (a pull of {pull:.1f} N)")
            return True
        return False

    def _to_container(self, state: WorldState, entering: bool) -> None:
        """Over the container, the bunch's bottom ``place_clearance`` above the rim; a bunch
        carried across the idle arm (the container on the other side) goes over that arm
        first, then down."""
        h = self.h
        c = h.sim.spec.container
        if entering:
            h.gaze = np.array([c.center[0], c.center[1], c.top_height])
            shoulder = h.observation_poses[h.arms.index(self.arm)].position
            # it hangs from the grasp down to its perceived bottom, or (perception saw only
            # part of it) as long as a bunch may be
            bunch = self.target.bunch
            hang = max(float(self.grasp.position[2] - (bunch.top[2] - bunch.extent[2])),
                       h.config.harvest.bunch_length)
            place = plan.place_pose(c.center, c.inner_half, c.top_height,
                                    hang + h.config.harvest.place_clearance, shoulder,
                                    margin=BUNCH_HALF_WIDTH)
            self._carry_goals = [place]
            idle = [a for a in h.arms if a != self.arm]
            if idle and (c.center[1] < 0) != (self.arm == "right"):
                over = h.tcp_pose(idle[0]).position[2] + IDLE_ARM_CLEARANCE + hang
                if over > place.position[2]:
                    self._carry_goals.insert(0, Pose(np.array([*place.position[:2], over]),
                                                     place.rotation))
        if self._carry_through(entering, c):
            self.fire("arrived", "over the container")

    def _carry_through(self, entering: bool, container=None) -> bool:
        """Follow :attr:`_carry_goals` one after the other holding the bunch; True once at
        the last (see :meth:`_carry`)."""
        arrived = self._carry(self._carry_goals[0], entering, container)
        if arrived and len(self._carry_goals) > 1:
            self._carry_goals.pop(0)
            self._carry(self._carry_goals[0], True, container)
            return False
        return arrived

    def _carry(self, goal: Pose, entering: bool, container=None) -> bool:
        """Follow ``goal`` holding the bunch (toward ``container``: at the transport speeds,
        out of the plant); True once there. The load gone means the bunch was lost, unless
        the TCP is over ``container`` (it then rests on the floor). A goal on the way not
        reached: carry on from where it is; the place pose (the last goal with ``container``)
        not reached: plan to it again at REPLAN_SPEED_SCALE of the speeds near the plant,
        CARRY_REPLANS times, then let go only if the TCP is over the opening, else stop
        holding it."""
        h = self.h
        if entering:
            self._carry_replans = 0
        if not entering and not self._carrying():
            if container is not None and self._over(container):
                self.fire("arrived", "over the container: the bunch rests in it")
                return False
            self._end_attempt("failed", "the bunch was lost while carried (load gone)")
            self.fire("bunch_lost", self.attempt.reason)
            return False
        result = self._move(goal, entering, transport=container is not None)
        if result != "goal_failed" or container is None or len(self._carry_goals) > 1:
            return result is not None
        if self._carry_replans < CARRY_REPLANS:
            self._carry_replans += 1
            h.motion.plan_from(self.arm, h.tcp_pose(self.arm), goal, h.time,
                               speed_scale=REPLAN_SPEED_SCALE)
            return False
        if self._over(container):
            return True
        self.safe_stop(f"the bunch cannot be carried over the container ({self.failure} "
                       f"after {CARRY_REPLANS} re-plans)")
        return False

    def _over(self, container) -> bool:
        """Whether the TCP is over ``container``'s opening."""
        tcp = self.h.tcp_position(self.arm)
        return container.contains(np.array([tcp[0], tcp[1], container.floor_height]))

    def _open_gripper(self, state: WorldState, entering: bool) -> None:
        h = self.h
        if entering:
            self.grippers_open()
        if self._in_state() >= h.config.harvest.gripper_close_time:
            self._end_attempt("placed", "let go over the container")
            self.fire("opened", "gripper open over the container")

    def _retreat(self, state: WorldState, entering: bool) -> None:
        """Back to the observation pose, the head turned back to the row: the torso turns
        with it, and the goal (carried with the torso) is followed as it moves for
        RETARGET_TIME, so that the arm ends out of the head camera's view and out of the
        other arm's way."""
        h = self.h
        if entering:
            self.grippers_open()
            self._end_attempt("failed", "ended without a harvest")
            h.gaze = ROW_GAZES[len(ROW_GAZES) // 2].copy()
            self._goal = h.observation_pose(self.arm)
        else:
            goal = h.observation_pose(self.arm)
            if math.dist(goal.position, self._goal.position) > RETARGET_DISTANCE \
                    and self._in_state() < RETARGET_TIME:
                self._goal = goal
                h.motion.plan_from(self.arm, h.tcp_pose(self.arm), goal, h.time,
                                   transport=True)
        result = self._move(self._goal, entering, transport=True)
        if result is not None:
            self.fire(result, self.failure if result == "goal_failed" else "back to observe")

    def _done(self, state: WorldState, entering: bool) -> None:
        self.h.motion.clear()

    def _stopped(self, state: WorldState, entering: bool) -> None:
        self.h.motion.clear()

    def grippers_open(self) -> None:
        """Open every gripper and scissors."""
        for arm in self.h.arms:
            self.h.grippers[arm] = False
            self.h.scissors[arm] = False
