"""Faults injected on purpose between what the world senses and what the mission sees.

:class:`FaultInjector` is built from the configuration's ``faults`` section
(:class:`~vendemmia.mission.config.FaultSettings`) and sits on the harvest's two sensor paths:

- the wrist force/torque readings (raw, sensor frame, before the wrench processing): bursts
  of white noise, NaN readings for some ticks, an extra bias (a drift after the tare);
- the camera frames perception runs on: a frame lost (it arrives black, with no valid
  depth), or a frame whose depth is all invalid (0).

The operator's faults (late, never, lets go early) are not injected here but configure the
simulated operator (:func:`world_config_with_faults`); the cut that fails is applied where
the cut pose is chosen (``FaultSettings.cut_miss``).

The injector keeps a log of what it did (:meth:`FaultInjector.report`): each fault that
actually happened in the run, when it first did, how often, and the outcome, read from the
state machine's transitions after it: ``safe_stop`` (with its reason), ``retry`` (a failed
cut looks again), ``help`` (the operator was asked), ``bunch_ended`` (the patience ran out),
``bunch_lost``, ``guided`` (an operator fault after which the robot still took the pose
where the operator left the tool), or ``absorbed`` (no reaction within
:data:`REACTION_WINDOW` of a sensor fault: the run went on as if nothing happened). A
faulty camera frame's outcome is the decision taken on perception's next result
(:data:`FRAME_DECISIONS`): ``absorbed`` (a cut point all the same, or a head scan that ends
the harvest with bunches seen: its share was done), ``retry`` (look again with the wrist
camera), ``help``, or ``nothing_seen`` (the head scan found no bunch, the harvest ends).
:func:`outcome` reads it from a run's summary as well (the aggregate does). Randomness
(noise, per-frame rates) comes from the run's seed, so a run with faults is as reproducible
as one without.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from vendemmia.camera import RgbdFrame
from vendemmia.mission.config import FaultSettings
from vendemmia.mission.machine import TransitionRecord
from vendemmia.validation import FloatArray
from vendemmia.world.simulation import WorldConfig

# s after a sensor fault's last occurrence within which a transition counts as its outcome
REACTION_WINDOW = 5.0
# s of reaction delay that stands for an operator who never comes (finite: validated)
NEVER = 1.0e9
# trigger of the state machine → the outcome it stands for (the first one after a fault)
REACTIONS = {
    "safe_stop": "safe_stop",
    "cut_failed": "retry",
    "asked": "help",
    "patience_expired": "bunch_ended",
    "bunch_lost": "bunch_lost",
}
# a perception decision after a faulty frame → its outcome
FRAME_DECISIONS = {
    "cut_point": "absorbed",
    "peduncle_predicted": "retry",
    "no_cut_point": "help",
    "nothing_left": "nothing_seen",
    "safe_stop": "safe_stop",
}
WRENCH_FAULTS = ("wrench_noise", "wrench_nan", "wrench_bias")
FRAME_FAULTS = ("frame_lost", "depth_invalid")
OPERATOR_FAULTS = ("operator_late", "operator_never", "operator_lets_go")
FAULT_KINDS = (*WRENCH_FAULTS, *FRAME_FAULTS, *OPERATOR_FAULTS, "cut_miss")


def world_config_with_faults(world: WorldConfig | None, faults: FaultSettings) -> WorldConfig:
    """``world`` (default: the world's defaults) with its operator changed by the operator
    faults: a reaction delay of ``operator_delay`` s (or :data:`NEVER`), a patience of
    ``operator_lets_go_after`` s of guiding."""
    world = world or WorldConfig()
    changes: dict[str, float] = {}
    if faults.operator_delay is not None:
        changes["reaction_delay"] = faults.operator_delay
    if faults.operator_never:
        changes["reaction_delay"] = NEVER
    if faults.operator_lets_go_after is not None:
        changes["patience"] = faults.operator_lets_go_after
    if not changes:
        return world
    return dataclasses.replace(world, operator=dataclasses.replace(world.operator, **changes))


@dataclasses.dataclass
class _Seen:
    """One fault kind as it happened: first and last time (s), how many ticks or frames."""

    first: float
    last: float
    count: int = 0


class FaultInjector:
    """The sensor-side faults of one run (see the module docstring).

    Args:
        settings: the configuration's ``faults`` section.
        seed: the run's seed (noise and per-frame draws).
        dt: s, the control period (a NaN fault lasts ``wrench_nan_ticks`` of them).
        arms: the wrists' names, in the order of the readings.
    """

    def __init__(self, settings: FaultSettings, seed: int, dt: float,
                 arms: Sequence[str] = ("left", "right")) -> None:
        self.settings = settings
        self.dt = float(dt)
        self._rng = np.random.default_rng([int(seed), 0x5EED_FA17])
        s = settings
        self._rows = [k for k, a in enumerate(arms) if s.wrench_arms in ("both", a)]
        self._bias = np.concatenate([s.wrench_bias, s.wrench_bias_torque])
        self._noise = np.repeat([s.wrench_noise, s.wrench_noise_torque], 3)
        self._wrench_faults = bool(
            (s.wrench_noise_duration > 0 and self._noise.any()) or s.wrench_nan_at is not None
            or self._bias.any())
        self._frames = 0
        self.seen: dict[str, _Seen] = {}

    def _note(self, kind: str, time: float) -> None:
        seen = self.seen.get(kind)
        if seen is None:
            seen = self.seen[kind] = _Seen(time, time)
        seen.last = time
        seen.count += 1

    # ------------------------------------------------------------------ the sensors

    def _in_burst(self, time: float) -> bool:
        s = self.settings
        if s.wrench_noise_duration <= 0 or time < s.wrench_noise_start:
            return False
        since = time - s.wrench_noise_start
        if s.wrench_noise_period > 0:
            since %= s.wrench_noise_period
        return since < s.wrench_noise_duration

    def wrenches(self, time: float, readings: FloatArray) -> FloatArray:
        """The raw wrist readings (arms, 6) [N; N·m] the mission gets at ``time`` (s):
        ``readings`` itself without a fault, else a faulty copy (C-contiguous float64)."""
        if not self._wrench_faults:
            return readings
        s, rows = self.settings, self._rows
        out = None
        if self._bias.any() and time >= s.wrench_bias_at:
            out = readings.copy()
            out[rows] += self._bias
            self._note("wrench_bias", time)
        if self._noise.any() and self._in_burst(time):
            out = readings.copy() if out is None else out
            out[rows] += self._noise * self._rng.standard_normal((len(rows), 6))
            self._note("wrench_noise", time)
        nan = self.seen.get("wrench_nan")
        if (s.wrench_nan_at is not None and time >= s.wrench_nan_at
                and (nan is None or nan.count < s.wrench_nan_ticks)):
            out = readings.copy() if out is None else out
            out[rows] = np.nan
            self._note("wrench_nan", time)
        return readings if out is None else out

    def frame(self, frame: RgbdFrame) -> RgbdFrame:
        """The camera frame perception gets instead of ``frame``: ``frame`` itself, or the
        same frame lost (black, no valid depth) or with its depth all invalid."""
        s = self.settings
        self._frames += 1
        k = self._frames
        draw_lost, draw_depth = self._rng.random(2)  # drawn every frame: reproducible
        if k in s.frame_drop or draw_lost < s.frame_drop_rate:
            self._note("frame_lost", frame.time)
            return dataclasses.replace(frame, rgb=np.zeros_like(frame.rgb),
                                       depth=np.zeros_like(frame.depth))
        if k in s.depth_invalid or draw_depth < s.depth_invalid_rate:
            self._note("depth_invalid", frame.time)
            return dataclasses.replace(frame, depth=np.zeros_like(frame.depth))
        return frame

    # ------------------------------------------------------------------ the record

    def _operator_faults(self, history: Sequence[TransitionRecord]) -> None:
        """The operator's faults happen when the operator is first asked for help."""
        s = self.settings
        asked = [r.time for r in history if r.trigger == "asked"]
        if not asked:
            return
        kinds = [("operator_late", s.operator_delay is not None and not s.operator_never),
                 ("operator_never", s.operator_never),
                 ("operator_lets_go", s.operator_lets_go_after is not None)]
        for kind, on in kinds:
            if on and kind not in self.seen:
                for t in asked:
                    self._note(kind, t)

    def report(self, history: Sequence[TransitionRecord]) -> list[dict[str, Any]]:
        """Every fault that happened in the run: ``kind``, ``first_at`` and ``last_at`` (s),
        ``count`` (ticks, frames or requests), ``outcome`` and the ``reason`` of the
        transition it is read from (see the module docstring)."""
        self._operator_faults(history)
        transitions = [{"time": round(r.time, 3), "trigger": r.trigger, "reason": r.reason}
                       for r in history]
        # a missed cut happens where the tools close at the shifted pose (the hold check
        # may keep the blades open there)
        closing = [r.time for r in history if r.target == "close_gripper"]
        s = self.settings
        if s.cut_miss > 0 and s.cut_miss_count > 0 and closing and "cut_miss" not in self.seen:
            for t in closing[:s.cut_miss_count]:
                self._note("cut_miss", t)
        out = []
        for kind in FAULT_KINDS:
            seen = self.seen.get(kind)
            if seen is None:
                continue
            first, last = round(seen.first, 3), round(seen.last, 3)
            result, reason = outcome(kind, first, last, transitions)
            out.append({"kind": kind, "first_at": first, "last_at": last,
                        "count": seen.count, "outcome": result, "reason": reason})
        return out


def outcome(kind: str, first_at: float, last_at: float,
            transitions: Sequence[Mapping[str, Any]]) -> tuple[str, str]:
    """The outcome of a fault of ``kind`` that happened from ``first_at`` to ``last_at`` (s)
    and the reason of the transition it is read from, given the run's ``transitions``
    (mappings with ``time``, ``trigger``, ``reason``, as in the run's summary); see the
    module docstring."""
    operator = kind in OPERATOR_FAULTS
    until = float("inf") if operator or kind in FRAME_FAULTS else last_at + REACTION_WINDOW
    after = [r for r in transitions if first_at <= r["time"] <= until]
    if operator:  # what became of the request the operator failed
        for r in after:
            if r["trigger"] == "released":
                return "guided", r["reason"]
            if r["trigger"] in ("patience_expired", "safe_stop"):
                return REACTIONS[r["trigger"]], r["reason"]
        return "absorbed", "the run ended while the operator was awaited"
    if kind in FRAME_FAULTS:  # the decision taken on perception's next result
        for r in after:
            decision = FRAME_DECISIONS.get(r["trigger"])
            if decision == "nothing_seen" and not r["reason"].startswith("0 bunches seen"):
                decision = "absorbed"  # bunches seen: the harvest had done its share
            if decision is not None:
                return decision, r["reason"]
        return "absorbed", "no decision after it"
    for r in after:
        if r["trigger"] in REACTIONS:
            return REACTIONS[r["trigger"]], r["reason"]
    return "absorbed", f"no reaction within {REACTION_WINDOW:g} s"
