"""``vendemmia harvest``'s options: --world and --backend over the configuration file's."""

from __future__ import annotations

import pytest

from vendemmia import cli
from vendemmia.mission import run as run_module


class _CapturedError(Exception):
    """Raised by the stand-in for the run, once it has the configuration."""


@pytest.fixture
def captured(monkeypatch):
    seen: dict = {}

    def run_harvest(scenario, seed, config, folder, **kwargs):
        seen["config"] = config
        raise _CapturedError

    monkeypatch.setattr(run_module, "run_harvest", run_harvest)
    return seen


def _harvest(tmp_path, *flags: str):
    path = tmp_path / "settings.toml"
    path.write_text('[world]\nlook = "vineyard"\n[harvest]\ndetector = "learned"\n')
    with pytest.raises(_CapturedError):
        cli.main(["harvest", "--config", str(path), "--no-record", "--out",
                  str(tmp_path / "run"), *flags])


def test_the_files_world_and_detector_hold_without_flags(tmp_path, captured):
    _harvest(tmp_path)
    assert captured["config"].world.look == "vineyard"
    assert captured["config"].harvest.detector == "learned"


def test_the_flags_override_the_file(tmp_path, captured):
    _harvest(tmp_path, "--world", "default", "--backend", "classical")
    config = captured["config"]
    assert config.world.look == "default" and config.harvest.detector == "classical"
    assert config.release.hold_time == 3.0  # the rest of the configuration is untouched


def test_an_unknown_look_is_refused_by_the_parser(tmp_path, capsys):
    with pytest.raises(SystemExit):
        cli.main(["harvest", "--world", "photo"])
    assert "--world" in capsys.readouterr().err


def test_the_names_agree_across_the_parser_the_config_and_perception():
    from typing import get_args

    from vendemmia.mission.config import HarvestSettings, WorldSettings
    from vendemmia.perception.detector import BACKENDS

    assert cli.BACKENDS == BACKENDS
    assert get_args(HarvestSettings.model_fields["detector"].annotation) == BACKENDS
    assert get_args(WorldSettings.model_fields["look"].annotation) == cli.LOOKS
