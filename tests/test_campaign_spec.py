"""A campaign's spec: validation naming the field, the grid's expansion, stable run ids; the
store's transactions and concurrent writers; the aggregate's interval. No simulation here."""

from __future__ import annotations

import multiprocessing
import sqlite3

import pytest

from vendemmia.campaign.aggregate import wilson_interval
from vendemmia.campaign.spec import load_spec, spec_from_mapping
from vendemmia.campaign.store import RunStore
from vendemmia.campaign.worker import execute_run
from vendemmia.errors import InputError

GRID = {
    "name": "grid",
    "scenarios": ["visible", "absent"],
    "seeds": "0-2",
    "base": {"harvest": {"max_bunches": 1}},
    "variants": {"nominal": {}, "noisy": {"faults": {"wrench_noise": 5.0,
                                                     "wrench_noise_duration": 1.0}}},
}


def test_the_grid_expands_with_stable_distinct_ids():
    runs = spec_from_mapping(GRID).expand()
    assert len(runs) == 2 * 3 * 2
    assert len({r.run_id for r in runs}) == len(runs)
    again = spec_from_mapping(GRID).expand()
    assert [r.run_id for r in runs] == [r.run_id for r in again]
    noisy = next(r for r in runs if r.variant == "noisy")
    assert noisy.config == {"harvest": {"max_bunches": 1},
                            "faults": {"wrench_noise": 5.0, "wrench_noise_duration": 1.0}}
    # A changed variant is a new run; an unchanged one keeps its id.
    changed = {**GRID, "variants": {**GRID["variants"], "noisy": {"faults": {
        "wrench_noise": 6.0, "wrench_noise_duration": 1.0}}}}
    ids = {(r.scenario, r.seed, r.variant): r.run_id for r in spec_from_mapping(changed).expand()}
    for r in runs:
        same = ids[r.scenario, r.seed, r.variant] == r.run_id
        assert same == (r.variant == "nominal")


@pytest.mark.parametrize(("values", "field"), [
    ({"variants": {"v": {"faults": {"wrench_noise": -1.0}}}}, "variants.v.faults.wrench_noise"),
    ({"variants": {"v": {"faults": {"operator_lets_go_after": 0.0}}}},
     "variants.v.faults.operator_lets_go_after"),
    ({"variants": {"v": {"faults": {"frame_drop_rate": 1.5}}}},
     "variants.v.faults.frame_drop_rate"),
    ({"variants": {"v": {"harvest": {"no_such": 1}}}}, "variants.v.harvest.no_such"),
    ({"base": {"harvest": {"patience": -1}}}, "base.harvest.patience"),
    ({"variants": {"v": {"timeout_s": -3}}}, "variants.v.timeout_s"),
    ({"scenarios": ["vineyard"]}, "scenarios"),
    ({"seeds": "a-b"}, "seeds"),
    ({"seeds": []}, "seeds"),
    ({"timeout_s": 0}, "timeout_s"),
    ({"runs": [{"scenario": "visible", "seed": 0, "variant": "missing"}]}, "runs.0.variant"),
    ({"unknown": 1}, "unknown"),
])
def test_a_bad_spec_names_its_field(values, field):
    with pytest.raises(InputError) as info:
        spec_from_mapping(values)
    assert info.value.field == field


def test_specs_read_from_toml_and_yaml_agree(tmp_path):
    (tmp_path / "c.toml").write_text(
        'name = "grid"\nscenarios = ["visible", "absent"]\nseeds = "0-2"\n'
        '[base.harvest]\nmax_bunches = 1\n[variants.nominal]\n'
        '[variants.noisy.faults]\nwrench_noise = 5.0\nwrench_noise_duration = 1.0\n')
    (tmp_path / "c.yaml").write_text(
        "name: grid\nscenarios: [visible, absent]\nseeds: 0-2\n"
        "base: {harvest: {max_bunches: 1}}\n"
        "variants:\n  nominal: {}\n  noisy: {faults: {wrench_noise: 5.0, "
        "wrench_noise_duration: 1.0}}\n")
    toml = [r.run_id for r in load_spec(tmp_path / "c.toml").expand()]
    yaml = [r.run_id for r in load_spec(tmp_path / "c.yaml").expand()]
    assert toml == yaml == [r.run_id for r in spec_from_mapping(GRID).expand()]
    (tmp_path / "bad.toml").write_text("scenarios = [")
    with pytest.raises(InputError, match="not valid TOML"):
        load_spec(tmp_path / "bad.toml")


def test_a_run_that_raises_comes_back_as_a_failed_result(tmp_path):
    run = spec_from_mapping(GRID).expand()[0]
    broken = type(run)(run.run_id, run.scenario, run.seed, run.variant,
                       {"harvest": {"patience": -1.0}}, run.timeout_s, run.record)
    result = execute_run(broken, str(tmp_path))
    assert result["status"] == "failed"
    assert result["reason"].startswith("InputError: harvest.patience")
    assert "Traceback" in result["traceback"]


def _result(run, status="completed", summary=None, t=0.0):
    return {"run_id": run.run_id, "run": run.as_dict(), "status": status, "reason": "",
            "traceback": "", "summary": summary or {"x": 1}, "started_at": t,
            "finished_at": t + 1.0, "worker": "test"}


def test_the_store_keeps_a_completed_result(tmp_path):
    runs = spec_from_mapping(GRID).expand()
    with RunStore(tmp_path / "s.sqlite") as store:
        store.record(_result(runs[0]), "a")
        store.record(_result(runs[1], "failed"), "a")
        assert store.finished([r.run_id for r in runs]) == {runs[0].run_id, runs[1].run_id}
        assert store.finished([r.run_id for r in runs], include_failed=False) == {
            runs[0].run_id}
        store.record(_result(runs[0], "failed", t=5.0), "b")  # never replaces a completion
        store.record(_result(runs[1], "completed", t=6.0), "b")  # a retry that succeeded
        rows = {r["run_id"]: r for r in store.results([runs[0].run_id, runs[1].run_id])}
        assert rows[runs[0].run_id]["status"] == "completed"
        assert rows[runs[0].run_id]["started_at"] == 0.0
        assert rows[runs[1].run_id]["status"] == "completed"
        assert rows[runs[1].run_id]["attempts"] == 2
        assert len(store.attempts()) == 4
        assert store.integrity() == "ok"


def _write_many(path: str, tag: str, count: int) -> None:
    runs = spec_from_mapping({**GRID, "seeds": f"0-{count - 1}", "name": tag,
                              "variants": {tag: {}}}).expand()
    with RunStore(path) as store:
        for run in runs:
            store.record(_result(run), tag)


def test_two_campaigns_writing_one_store_do_not_corrupt_it(tmp_path):
    path = str(tmp_path / "shared.sqlite")
    RunStore(path).close()
    context = multiprocessing.get_context("spawn")
    writers = [context.Process(target=_write_many, args=(path, tag, 60)) for tag in ("a", "b")]
    for w in writers:
        w.start()
    for w in writers:
        w.join(60)
        assert w.exitcode == 0
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert db.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 2 * 2 * 60
    assert db.execute("SELECT COUNT(*) FROM attempts").fetchone()[0] == 2 * 2 * 60
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_wilson_interval():
    low, high = wilson_interval(19, 20)
    assert low == pytest.approx(0.7639, abs=1e-4) and high == pytest.approx(0.9911, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)
    assert wilson_interval(0, 0) == (0.0, 1.0)
