"""The shared-control state machine of the paper's Fig. 4, written as data.

One table of states (each with the control mode of the working arm: yellow *autonomous*,
orange *hand-guiding* in the paper's figure) and one table of transitions (source, trigger,
target). The harvest loop computes the triggers from what it senses; :class:`StateMachine`
only takes a transition the table has, and records each with its time and reason. The
diagram in a run folder is drawn from these same tables (:func:`to_dot`), so code and
picture cannot disagree.

The sequence for one bunch: a head scan; a confident cut point → harvest autonomously;
none → bring the closer wrist camera to a viewing pose and look again → confident: harvest;
none → ask for help by speech and switch the arm to hand-guiding → when the operator lets go,
take the tool's pose at that moment as the cut pose and finish autonomously (back to that pose
if anything moved the free arm since, grasp, cut, place) → the next bunch. A goal that is
not reached asks for help; a failed cut looks again (up to the configured retries), then asks
for help; an operator who does not come, or does not let go, within the patience time ends
that bunch.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from vendemmia.errors import InputError, VendemmiaError
from vendemmia.types import ArmMode

AUTONOMOUS = ArmMode.AUTONOMOUS
HAND_GUIDING = ArmMode.HAND_GUIDING


class MissionError(VendemmiaError, RuntimeError):
    """The mission asked for a transition its table does not have."""


@dataclass(frozen=True)
class State:
    """One state: its name, the working arm's control mode and what it does."""

    name: str
    mode: ArmMode
    description: str


@dataclass(frozen=True)
class Transition:
    """``source`` → ``target`` when ``trigger`` happens."""

    source: str
    trigger: str
    target: str


@dataclass(frozen=True)
class TransitionRecord:
    """A transition taken: simulated time (s), states, trigger and why."""

    time: float
    source: str
    target: str
    trigger: str
    reason: str


STATES: tuple[State, ...] = (
    State("head_scan", AUTONOMOUS, "look at the row with the head camera, choose a bunch"),
    State("move_to_view", AUTONOMOUS, "bring the wrist camera close to the bunch"),
    State("wrist_scan", AUTONOMOUS, "look again with the wrist camera"),
    State("ask_help", AUTONOMOUS, "ask the operator for help by speech"),
    State("hand_guiding", HAND_GUIDING, "the operator leads the end-effector to the cut"),
    State("pre_grasp", AUTONOMOUS, "reach the pre-grasp pose"),
    State("grasp", AUTONOMOUS, "reach the cut pose"),
    State("close_gripper", AUTONOMOUS, "close the gripper on the peduncle"),
    State("check_hold", AUTONOMOUS, "raise the closed fingers a little: the bunch's weight "
          "on the wrist tells they hold its stem"),
    State("cut", AUTONOMOUS, "close the scissors"),
    State("back_off", AUTONOMOUS, "a failed cut: open the tools, back off (to look again, or "
          "to ask for help out of the canopy)"),
    State("lift", AUTONOMOUS, "draw the bunch out (the stem cut? held?), raise it"),
    State("to_container", AUTONOMOUS, "carry the bunch over the container"),
    State("open_gripper", AUTONOMOUS, "let the bunch go into the container"),
    State("retreat", AUTONOMOUS, "back to the observation pose"),
    State("done", AUTONOMOUS, "nothing left to harvest"),
    State("stopped", AUTONOMOUS, "safe stop: zero velocity, with a reason"),
)

TRANSITIONS: tuple[Transition, ...] = (
    Transition("head_scan", "cut_point", "pre_grasp"),
    Transition("head_scan", "peduncle_predicted", "move_to_view"),
    Transition("head_scan", "nothing_left", "done"),
    Transition("move_to_view", "arrived", "wrist_scan"),
    Transition("move_to_view", "goal_failed", "ask_help"),
    Transition("wrist_scan", "cut_point", "pre_grasp"),
    Transition("wrist_scan", "no_cut_point", "ask_help"),
    Transition("ask_help", "asked", "hand_guiding"),
    Transition("ask_help", "gave_up", "retreat"),
    Transition("hand_guiding", "released", "grasp"),
    Transition("hand_guiding", "patience_expired", "retreat"),
    Transition("pre_grasp", "arrived", "grasp"),
    Transition("pre_grasp", "goal_failed", "ask_help"),
    Transition("grasp", "arrived", "close_gripper"),
    Transition("grasp", "goal_failed", "ask_help"),
    Transition("close_gripper", "closed", "check_hold"),
    Transition("check_hold", "holding", "cut"),
    Transition("check_hold", "cut_failed", "back_off"),
    Transition("check_hold", "cut_failed_again", "back_off"),
    Transition("close_gripper", "cut_failed", "back_off"),
    Transition("close_gripper", "cut_failed_again", "back_off"),
    Transition("cut", "cut_made", "lift"),
    Transition("back_off", "arrived", "move_to_view"),
    Transition("back_off", "help_needed", "ask_help"),
    Transition("back_off", "goal_failed", "ask_help"),
    Transition("lift", "arrived", "to_container"),
    Transition("lift", "cut_failed", "back_off"),
    Transition("lift", "cut_failed_again", "ask_help"),
    Transition("lift", "bunch_lost", "retreat"),
    Transition("to_container", "arrived", "open_gripper"),
    Transition("to_container", "bunch_lost", "retreat"),
    Transition("open_gripper", "opened", "retreat"),
    Transition("retreat", "arrived", "head_scan"),
    Transition("retreat", "goal_failed", "head_scan"),
    *(Transition(s.name, "safe_stop", "stopped") for s in STATES
      if s.name not in ("done", "stopped")),
)

INITIAL = "head_scan"
FINAL = ("done", "stopped")


class StateMachine:
    """The current state and the record of every transition taken (see module docstring)."""

    def __init__(self, states: tuple[State, ...] = STATES,
                 transitions: tuple[Transition, ...] = TRANSITIONS,
                 initial: str = INITIAL) -> None:
        self.states = {s.name: s for s in states}
        self._next = {(t.source, t.trigger): t.target for t in transitions}
        for t in transitions:
            for name in (t.source, t.target):
                if name not in self.states:
                    raise InputError("transitions", f"{t} names an unknown state {name!r}")
        if initial not in self.states:
            raise InputError("initial", f"unknown state {initial!r}")
        self.state = initial
        self.entered_at = 0.0
        self.history: list[TransitionRecord] = []

    @property
    def mode(self) -> ArmMode:
        """The working arm's control mode in the current state."""
        return self.states[self.state].mode

    @property
    def finished(self) -> bool:
        """True in a final state."""
        return self.state in FINAL

    def triggers(self) -> tuple[str, ...]:
        """The triggers the current state answers to."""
        return tuple(trig for (src, trig) in self._next if src == self.state)

    def fire(self, trigger: str, time: float, reason: str) -> TransitionRecord:
        """Take the transition of ``trigger`` from the current state at ``time`` (s)."""
        target = self._next.get((self.state, trigger))
        if target is None:
            raise MissionError(f"no transition from {self.state!r} on {trigger!r} "
                               f"(it answers to {', '.join(self.triggers())})")
        record = TransitionRecord(time, self.state, target, trigger, reason)
        self.history.append(record)
        self.state = target
        self.entered_at = time
        return record


_FILL = {AUTONOMOUS: "#fff3a0", HAND_GUIDING: "#ffb870"}


def to_dot(states: tuple[State, ...] = STATES,
           transitions: tuple[Transition, ...] = TRANSITIONS) -> str:
    """The machine as a Graphviz ``dot`` graph (the paper's colours: yellow autonomous,
    orange hand-guiding). The safe stop, reachable from every state, is one dashed edge."""
    lines = ["digraph harvest {", '  rankdir=TB; node [shape=box, style="rounded,filled", '
             'fontname="Helvetica"]; edge [fontname="Helvetica", fontsize=10];']
    for s in states:
        label = f"{s.name}\\n{s.description}"
        lines.append(f'  "{s.name}" [label="{label}", fillcolor="{_FILL[s.mode]}"];')
    lines.append('  "any state" [shape=plaintext, style=""];')
    for t in transitions:
        if t.trigger == "safe_stop":
            continue
        lines.append(f'  "{t.source}" -> "{t.target}" [label="{t.trigger}"];')
    lines.append('  "any state" -> "stopped" [label="safe_stop", style=dashed];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def draw(path: str | Path) -> list[Path]:
    """Write the diagram next to ``path``: the ``.dot`` source always, and a ``.png`` and an
    ``.svg`` when Graphviz's ``dot`` is installed. Returns the files written."""
    base = Path(path).with_suffix("")
    source = base.with_suffix(".dot")
    source.write_text(to_dot())
    written = [source]
    dot = shutil.which("dot")
    if dot is not None:
        for fmt in ("png", "svg"):
            out = base.with_suffix(f".{fmt}")
            subprocess.run([dot, f"-T{fmt}", str(source), "-o", str(out)], check=True,
                           capture_output=True, timeout=30)
            written.append(out)
    return written
