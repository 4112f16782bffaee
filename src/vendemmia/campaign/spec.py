"""A campaign's specification: scenarios × seeds × configuration variants, validated, and
its expansion into runs, each with a stable id.

A spec is a TOML or YAML file::

    name = "faults"
    scenarios = ["visible", "occluded", "absent"]
    seeds = "0-9"              # or a list, [0, 3, 7]
    timeout_s = 300            # wall-clock seconds a run may take
    record = false             # the bag and figures of every run (slow)

    [base.harvest]             # overrides of the harvest's configuration, for every run
    max_bunches = 1

    [variants.nominal]         # one table per variant: overrides on top of ``base``

    [variants.sensors.faults]
    wrench_noise = 5.0
    wrench_noise_duration = 1.0

A variant's tables are those of :class:`~vendemmia.mission.config.HarvestConfig`
(``release``, ``motion``, ``harvest``, ``record``, ``faults``, ``world``), merged key by key over
``base``; a variant may also set its own ``timeout_s``. Instead of the grid, ``runs`` lists
the runs one by one (``{scenario, seed, variant}``). Every run's configuration is validated
when the spec is read: a bad value raises :class:`~vendemmia.errors.InputError` naming the
field, e.g. ``variants.sensors.faults.wrench_noise``.

A run's id is a hash of its scenario, seed, variant name and resolved configuration (and
whether it is recorded): the same run in a later campaign, or after an interruption, has the
same id, and a changed variant gets new ids.
"""

from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from vendemmia.errors import InputError
from vendemmia.mission.config import HarvestConfig
from vendemmia.world.scenario import Scenario

TIMEOUT_KEY = "timeout_s"


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: plain data, sent to the workers as is.

    Attributes:
        run_id: 16 hex digits (see the module docstring).
        scenario, seed, variant: what it runs.
        config: the resolved overrides of the harvest configuration (base + variant).
        timeout_s: wall-clock seconds it may take.
        record: whether it writes the bag and figures.
    """

    run_id: str
    scenario: str
    seed: int
    variant: str
    config: dict[str, Any]
    timeout_s: float
    record: bool

    def as_dict(self) -> dict[str, Any]:
        """JSON-able, for the store."""
        return {"run_id": self.run_id, "scenario": self.scenario, "seed": self.seed,
                "variant": self.variant, "config": self.config, "timeout_s": self.timeout_s,
                "record": self.record}


class RunEntry(BaseModel):
    """One run listed by hand in ``runs``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    scenario: str
    seed: Annotated[int, Field(ge=0)]
    variant: str = "nominal"


class CampaignSpec(BaseModel):
    """A campaign (see the module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "campaign"
    scenarios: list[str] = Field(default_factory=lambda: ["occluded"], min_length=1)
    seeds: list[Annotated[int, Field(ge=0)]] = Field(default_factory=lambda: [0], min_length=1)
    variants: dict[str, dict[str, Any]] = Field(default_factory=lambda: {"nominal": {}},
                                                min_length=1)
    base: dict[str, Any] = Field(default_factory=dict)
    runs: list[RunEntry] | None = None
    timeout_s: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] = 600.0
    record: bool = False

    @field_validator("seeds", mode="before")
    @classmethod
    def _seed_range(cls, value: Any) -> Any:
        """``"0-9"`` → 0 … 9; ``"1,4"`` → [1, 4]; a single int → [it]."""
        if isinstance(value, int):
            return [value]
        if isinstance(value, str):
            text = value.strip()
            try:
                if "-" in text:
                    first, last = (int(v) for v in text.split("-", 1))
                    return list(range(first, last + 1))
                return [int(v) for v in text.split(",")]
            except ValueError:
                raise ValueError(f"expected A-B or a comma-separated list, got {value!r}") \
                    from None
        return value

    @field_validator("scenarios")
    @classmethod
    def _known_scenarios(cls, value: list[str]) -> list[str]:
        return [Scenario.parse(v).value for v in value]

    def expand(self) -> list[RunSpec]:
        """Every run of the campaign, in a stable order; configurations validated."""
        resolved = {name: self._resolve(name) for name in self.variants}
        if self.runs is not None:
            entries = [(Scenario.parse(r.scenario, f"runs.{k}.scenario").value, r.seed,
                        r.variant) for k, r in enumerate(self.runs)]
            for k, (_, _, variant) in enumerate(entries):
                if variant not in resolved:
                    raise InputError(f"runs.{k}.variant", f"unknown variant {variant!r}")
        else:
            entries = [(s, seed, v) for s in self.scenarios for v in self.variants
                       for seed in self.seeds]
        out, seen = [], set()
        for scenario, seed, variant in entries:
            config, timeout = resolved[variant]
            run = RunSpec(run_id(scenario, seed, variant, config, self.record), scenario, seed,
                          variant, config, timeout, self.record)
            if run.run_id not in seen:
                seen.add(run.run_id)
                out.append(run)
        return out

    def _resolve(self, name: str) -> tuple[dict[str, Any], float]:
        """The variant's configuration over ``base`` (validated) and its time-out (s)."""
        overrides = copy.deepcopy(self.variants[name] or {})
        timeout = overrides.pop(TIMEOUT_KEY, self.timeout_s)
        if isinstance(timeout, bool) or not isinstance(timeout, int | float) or not \
                0.0 < float(timeout) < float("inf"):
            raise InputError(f"variants.{name}.{TIMEOUT_KEY}",
                             f"expected a positive number of seconds, got {timeout!r}")
        config = merge(self.base, overrides)
        for where, values in (("base", self.base), (f"variants.{name}", config)):
            try:
                HarvestConfig.from_mapping(values)
            except InputError as exc:
                raise InputError(f"{where}.{exc.field}", str(exc).split(": ", 1)[-1]) \
                    from None
        return config, float(timeout)


def merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in, key by key into nested tables (copies)."""
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def run_id(scenario: str, seed: int, variant: str, config: dict[str, Any],
           record: bool = False) -> str:
    """The run's stable id: 16 hex digits of the SHA-256 of its canonical JSON."""
    text = json.dumps({"scenario": scenario, "seed": int(seed), "variant": variant,
                       "config": config, "record": bool(record)},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def spec_from_mapping(values: dict[str, Any]) -> CampaignSpec:
    """A spec from plain data; InputError names the first bad field. The runs are expanded
    once here, so that every variant's configuration is checked."""
    try:
        spec = CampaignSpec.model_validate(values)
    except ValidationError as exc:
        error = exc.errors()[0]
        field = ".".join(str(p) for p in error["loc"]) or "spec"
        message = error["msg"]
        if "ctx" in error and "error" in error["ctx"]:
            inner = error["ctx"]["error"]
            if isinstance(inner, InputError):
                message = str(inner).split(": ", 1)[-1]
        raise InputError(field, message) from None
    spec.expand()
    return spec


def load_spec(path: str | Path) -> CampaignSpec:
    """Read a spec from a TOML (``.toml``) or YAML (``.yaml``, ``.yml``) file."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise InputError("spec", f"cannot read {p}: {exc.strerror}") from None
    if p.suffix.lower() in (".yaml", ".yml"):
        import yaml

        try:
            values = yaml.safe_load(text) or {}
        except yaml.YAMLError as exc:
            raise InputError("spec", f"{p} is not valid YAML: {exc}") from None
    else:
        try:
            values = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError("spec", f"{p} is not valid TOML: {exc}") from None
    if not isinstance(values, dict):
        raise InputError("spec", f"{p} must hold a table at its top level")
    return spec_from_mapping(values)
