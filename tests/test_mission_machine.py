"""The state machine: code and diagram from one table, every transition walked."""

from __future__ import annotations

import shutil

import pytest

from vendemmia.mission import machine
from vendemmia.mission.machine import STATES, TRANSITIONS, MissionError, StateMachine
from vendemmia.types import ArmMode


@pytest.mark.parametrize("transition", TRANSITIONS, ids=lambda t: f"{t.source}-{t.trigger}")
def test_every_transition_of_the_table_is_taken(transition):
    m = StateMachine(initial=transition.source)
    record = m.fire(transition.trigger, 1.5, "because")
    assert m.state == transition.target
    assert (record.time, record.source, record.target, record.reason) == (
        1.5, transition.source, transition.target, "because")
    assert m.history == [record] and m.entered_at == 1.5


def test_a_transition_not_in_the_table_is_refused():
    m = StateMachine()
    with pytest.raises(MissionError, match="head_scan"):
        m.fire("released", 0.0, "")
    assert m.state == "head_scan" and not m.history


def test_every_state_is_reachable_and_only_finals_are_dead_ends():
    targets = {t.target for t in TRANSITIONS} | {machine.INITIAL}
    sources = {t.source for t in TRANSITIONS}
    for s in STATES:
        assert s.name in targets, s.name
        assert (s.name in sources) != (s.name in machine.FINAL), s.name


def test_the_papers_sequence_is_in_the_table():
    m = StateMachine()
    for trigger in ("peduncle_predicted", "arrived", "no_cut_point", "asked", "released",
                    "arrived", "closed", "holding", "cut_made", "arrived", "arrived", "opened",
                    "arrived"):
        m.fire(trigger, 0.0, "")
    assert [r.target for r in m.history][3:5] == ["hand_guiding", "grasp"]
    assert m.state == "head_scan"
    assert m.states["hand_guiding"].mode is ArmMode.HAND_GUIDING
    assert all(s.mode is ArmMode.AUTONOMOUS for s in STATES if s.name != "hand_guiding")


def test_the_diagram_has_every_state_and_transition():
    dot = machine.to_dot()
    for s in STATES:
        assert f'"{s.name}" [label=' in dot
    for t in TRANSITIONS:
        if t.trigger != "safe_stop":
            assert f'"{t.source}" -> "{t.target}" [label="{t.trigger}"]' in dot
    assert '"any state" -> "stopped" [label="safe_stop"' in dot


@pytest.mark.skipif(shutil.which("dot") is None, reason="graphviz's dot is not installed")
def test_the_diagram_is_drawn(tmp_path):
    written = machine.draw(tmp_path / "state_machine")
    png = tmp_path / "state_machine.png"
    assert png in written and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "hand_guiding" in (tmp_path / "state_machine.svg").read_text()
