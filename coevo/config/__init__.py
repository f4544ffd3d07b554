"""The run configuration: pydantic models, the single source of defaults.

A run is one TOML or YAML file (every key optional) plus ``--set a.b=value``
overrides. Defaults are the study's settings (``examples/study.toml`` spells out
its whole configuration), except that validation starts at generation 0 (study:
2500), partitioning is off (study: on) and the penalty does not grow (``rate`` 1;
study: 1.03). ``coevo train`` with no file runs :data:`QUICKSTART`.

Every model forbids unknown keys; errors are reported as one line naming the
field and what is allowed (:func:`format_validation_error`).

The package: this module (the models, `load_config`), ``document`` (the file and
the overrides as a nested mapping, before validation; re-exported here) and
``checks`` (what a document passes before pydantic sees it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic.fields import FieldInfo

from coevo.body.ant_settings import AntSettings
from coevo.constraints import CONSTRAINTS
from coevo.encoders import ENCODERS
from coevo.encoders.base import N_MORPH
from coevo.config.document import (  # noqa: F401  (re-exported: the loading half of the config)
    ConfigArgumentError, ConfigError, key_path, apply_overrides, flat_keys, parse_value, read_config_file,
)
from coevo.body.morphology import MorphologyBounds
from coevo.run.normalisation import ObsNormConfig
from coevo.run.restart import RestartConfig
from coevo.plugins import load_plugins
from coevo.run.schedules import SCHEDULES
from coevo.strategies import OPTIMIZERS, XNESConfig

load_plugins()  # installed plugins register their members before a config is parsed (coevo.plugins)

# each family's union of member configs, derived by its registry (the one place);
# a member registered after this import joins them (_rebuild_member_fields)
OptimizerConfig = OPTIMIZERS.config_union()
EncoderConfig = ENCODERS.config_union()
ConstraintConfig = CONSTRAINTS.config_union()


def _member_fields() -> list[tuple[Any, str, Any]]:
    """``(model, field, annotation)`` of every config field that picks a family member."""
    return [(TrainingConfig, "schedule", SCHEDULES.literal()),
            (RunConfig, "optimizer", OPTIMIZERS.config_union()),
            (RunConfig, "encoder", ENCODERS.config_union()),
            (RunConfig, "constraints", CONSTRAINTS.config_union())]


def _rebuild_member_fields() -> None:
    """After a registration made once this module is imported (a plugin imported
    late, a member registered in a script), the member fields take the registries'
    unions and the models are rebuilt, so registration order does not matter."""
    if "RunConfig" not in globals():
        return  # a registration while this module is imported: the models are made below
    from coevo.registry import retype_fields

    retype_fields(_member_fields())  # TrainingConfig first: RunConfig holds it
    for section, members in _STRATEGY_SECTIONS.items():
        members.update(_union_members(RunConfig.model_fields[section].annotation))
        _UNION_TAGS.update(members)


for _registry in (OPTIMIZERS, ENCODERS, CONSTRAINTS, SCHEDULES):
    _registry.on_register(_rebuild_member_fields)


class _Model(BaseModel):
    model_config = ConfigDict(allow_inf_nan=False, extra="forbid", validate_assignment=True)


class BudgetConfig(_Model):
    """Whichever limit is reached first ends the run cleanly, with everything saved."""

    generations: int | None = Field(5000, ge=1, description="Generations to run (None: no limit).")
    evaluations: int | None = Field(None, ge=1, description="Episodes simulated, validation included.")
    env_steps: int | None = Field(
        None, ge=1, description="Control steps simulated (each is frame_skip=5 MuJoCo steps)."
    )
    wall_time_s: float | None = Field(None, gt=0, description="Wall-clock seconds (not reproducible).")

    @model_validator(mode="after")
    def _some_limit(self) -> "BudgetConfig":
        if all(v is None for v in (self.generations, self.evaluations, self.env_steps, self.wall_time_s)):
            raise ValueError("set at least one of generations, evaluations, env_steps, wall_time_s")
        return self


class GenomeConfig(_Model):
    """The initial population's mean: uniform in [init_low, init_high] per gene."""

    init_low: float = Field(-0.1, ge=-1e6, le=1e6, description="Lower end of the uniform initial genes.")
    init_high: float = Field(0.1, ge=-1e6, le=1e6, description="Upper end of the uniform initial genes.")
    body_start: tuple[float, ...] | None = Field(None, description="The body every search starts from: 16 values, m, "
        "in the fixed encoder's order, in bounds; an invertible encoder (direct). None: a random body per seed.")

    @model_validator(mode="after")
    def _order(self) -> "GenomeConfig":
        if not self.init_low < self.init_high:
            raise ValueError("init_low must be < init_high")
        if self.body_start is not None and len(self.body_start) != N_MORPH:
            raise ValueError(f"body_start needs {N_MORPH} values (metres), got {len(self.body_start)}")
        return self


def _study(name: str, default: Any, *more: Any) -> Any:
    """``AntSettings``' field ``name`` (its type, bounds and description, declared
    there once) with the study's default, and ``more`` constraints (``Field``s)."""
    ant_v5 = AntSettings.model_fields[name]
    described = Field(description=f"{ant_v5.description} (Ant-v5: {ant_v5.default})")
    return FieldInfo.merge_field_infos(ant_v5, described, *more, default=default)


class EnvConfig(AntSettings):
    """Episode settings: every ``AntSettings`` field (``coevo.body.ant_settings``) and
    the episode length. ``settings()`` is what a ``Job`` carries.

    The defaults are the study's where they differ from Ant-v5's (Triebold's reward:
    forward velocity − 0.5·Σa², no healthy bonus, no contact cost, no unhealthy
    termination; stall and flip terminations on). The observation stays the
    controller's 27 numbers.
    """

    model_config = ConfigDict(allow_inf_nan=False)  # frozen, no unknown keys: AntSettings'

    ctrl_cost_weight: float = _study("ctrl_cost_weight", 0.5, Field(ge=0))
    contact_cost_weight: float = _study("contact_cost_weight", 0.0, Field(ge=0))
    healthy_reward: float = _study("healthy_reward", 0.0)
    terminate_when_unhealthy: bool = _study("terminate_when_unhealthy", False)
    stall_window: int | None = _study("stall_window", 300)
    flip_threshold: float | None = _study("flip_threshold", -0.75)
    episode_steps: int = Field(1000, ge=1, description="Control steps per episode (0.05 s each).")

    @field_validator("include_cfrc_ext_in_observation", "exclude_current_positions_from_observation")
    @classmethod
    def _controller_observation(cls, value: bool, info: Any) -> bool:
        if value != AntSettings.model_fields[info.field_name].default:
            raise ValueError(f"must be {not value}: the controller takes the 27 default observations")
        return value

    def settings(self) -> AntSettings:
        """The episodes' settings, typed and frozen (the episode length is the job's ``max_steps``)."""
        return AntSettings(**{k: getattr(self, k) for k in AntSettings.model_fields})


class PartitionConfig(_Model):
    """Environment partitioning (the study's later version)."""

    enabled: bool = Field(False, description="Partition the environments when the generalist stops improving.")
    patience: int = Field(300, ge=1, description="Generations without improvement of g before partitioning (study: 200-500).")


TerrainList = list[str]


class TrainingConfig(_Model):
    """Which environments train and validate, and when."""

    suite: str | None = Field("train", description="Built-in suite of training environments (train, test).")
    terrains: TerrainList | None = Field(
        None, description="Explicit training terrains (spec strings), instead of the default suite (a suite other than train with them is refused)."
    )
    schedule: SCHEDULES.literal() = Field(  # type: ignore[valid-type]
        "incremental", description="Which training environment each generation uses."
    )
    fixed_index: int = Field(0, ge=0, description="With schedule=fixed: the index of the one environment in E.")
    validation_suite: str | None = Field(None, description="Validation suite; None with validation_terrains None: V = E.")
    validation_terrains: TerrainList | None = Field(None, description="Explicit validation terrains, instead of validation_suite (both set is refused).")
    validate_from: int = Field(0, ge=0, description="First generation that validates (study: 2500 of 5000).")
    validate_every: int = Field(1, ge=1, description="Validate every n generations from validate_from.")
    validation_steps: int | None = Field(
        None, ge=1, le=1_000_000,
        description="Control steps of a validation episode (None: env.episode_steps, the study's); the test yardstick is 1000.",
    )
    validation_candidate: Literal["best", "center"] = Field(
        "best",
        description="Who a validating generation scores on V: best (the generation's best, the study's) or center "
        "(the search distribution's mean after the generation's update, as OpenAI-ES reports its policy).",
    )
    envs_per_generation: int = Field(
        1, ge=1, le=1000, description="Environments of E each individual is scored on per generation (mean return); study: 1."
    )
    partition: PartitionConfig = Field(default_factory=PartitionConfig)
    restart: RestartConfig = Field(default_factory=RestartConfig)

    @field_validator("terrains", "validation_terrains")
    @classmethod
    def _some_terrains(cls, terrains: list[str] | None, info) -> list[str] | None:
        if terrains is not None and not terrains:
            unset = "train on the suite" if info.field_name == "terrains" else "V = E or validation_suite"
            raise ValueError(f"an empty list; give terrain specs, or leave it unset ({unset})")
        return terrains

    @model_validator(mode="after")
    def _checks(self) -> "TrainingConfig":
        if self.suite is None and not self.terrains:
            raise ValueError("give a suite or a non-empty list of terrains")
        default_suite = type(self).model_fields["suite"].default
        if self.terrains is not None and self.suite not in (None, default_suite):
            raise ValueError(f"suite {self.suite!r} and terrains are both set; terrains would replace the suite: set one")
        if self.validation_terrains is not None and self.validation_suite is not None:
            raise ValueError(f"validation_suite {self.validation_suite!r} and validation_terrains are both set; "
                             "set one")
        if self.partition.enabled and self.schedule == "fixed":
            raise ValueError("partition.enabled does not go with schedule=fixed (a specialist has one environment)")
        if self.partition.enabled and (self.validation_suite or self.validation_terrains):
            raise ValueError("partition.enabled needs V = E: leave validation_suite and validation_terrains unset")
        if self.partition.enabled and self.restart.enabled:
            raise ValueError("restart.enabled and partition.enabled are both on (both act when g stops improving): turn one off")
        return self


class RunConfig(_Model):
    """Everything that defines a run. The same config and seed give the same archive."""

    seed: int = Field(0, ge=0, description="The one seed: a numpy SeedSequence spawned per component.")
    budget: BudgetConfig = Field(default_factory=BudgetConfig)
    optimizer: OptimizerConfig = Field(default_factory=XNESConfig)
    genome: GenomeConfig = Field(default_factory=GenomeConfig)
    morphology: MorphologyBounds = Field(default_factory=MorphologyBounds, description="Bounds of the 16 leg parameters, m.")
    encoder: EncoderConfig = Field(default_factory=lambda: _first(EncoderConfig)())
    constraints: ConstraintConfig = Field(default_factory=lambda: _first(ConstraintConfig)())
    env: EnvConfig = Field(default_factory=EnvConfig)
    training: TrainingConfig = Field(default_factory=TrainingConfig)
    obs_norm: ObsNormConfig = Field(default_factory=ObsNormConfig)
    checkpoint_every: int = Field(1, ge=1, description="Write the checkpoint every n generations.")

    @property
    def validation_episode_steps(self) -> int:
        """Control steps of a validation episode: the length the archive's scores are
        measured on, so also what ``evaluate``, ``compare``, ``render`` and ``report``
        replay an entry for unless told otherwise."""
        return self.training.validation_steps or self.env.episode_steps

    @model_validator(mode="after")
    def _restart_grows_popsize(self) -> "RunConfig":
        if self.training.restart.enabled and "popsize" not in type(self.optimizer).model_fields:
            raise ValueError(f"training.restart.enabled: optimizer {self.optimizer.kind!r} has no popsize to grow; "
                             "turn restarts off or use an optimizer with one")
        return self


def _first(union: Any) -> type:
    """The first member of an ``Annotated[Union[...], discriminator]`` (the default)."""
    args = getattr(union, "__args__", ())
    inner = args[0] if args else union
    members = getattr(inner, "__args__", None)
    return members[0] if members else inner


# --------------------------------------------------------------------------- quickstart

QUICKSTART: dict[str, Any] = {
    "seed": 0,
    "budget": {"env_steps": 1_500_000},  # ~150-250 generations: the default 5000 never binds
    "optimizer": {"kind": "snes", "sigma0": 0.05, "mirrored": True},
    "constraints": {"kind": "repair"},
    "env": {"episode_steps": 500, "stall_window": 100, "ctrl_cost_weight": 0.1},
    "training": {"suite": "train", "validate_from": 0, "validate_every": 10, "validation_steps": 1000},
    "obs_norm": {"enabled": True},
}
"""``coevo train`` with no config: the walker recipe (``examples/walker.toml``) for
1.5 × 10⁶ control steps, about six minutes on 2 cores.

It trains on the 49-environment train suite and differs from the study's settings as
the recipe does (docs/learning.md says what each ingredient does): SNES with mirrored
samples, observation normalisation, control cost 0.1, ``repair``, 500-step training
episodes (stall window 100), validation every 10 generations from the start on
1000-step episodes."""


# --------------------------------------------------------------------------- loading


def format_validation_error(err: ValidationError) -> str:
    """One line per problem, the first one first: ``field.path: message (got value)``."""
    from coevo.config.checks import quoted

    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"] if not (isinstance(p, str) and p in _UNION_TAGS))
        msg = e["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        got = e.get("input")
        shown = "" if e["type"] in ("extra_forbidden", "missing") or isinstance(got, dict) else f" (got {quoted(got)})"
        named = not loc and " " not in msg.split(":", 1)[0]  # a check across sections names its own field
        lines.append(f"{msg}{shown}" if named else f"{loc or 'config'}: {msg}{shown}")
    return lines[0] if len(lines) == 1 else lines[0] + f" (and {len(lines) - 1} more problem(s))"


def _union_members(union: Any) -> dict[str, type[BaseModel]]:
    """``kind`` -> config model of a discriminated union."""
    inner = union.__args__[0] if hasattr(union, "__metadata__") else union
    return {m.model_fields["kind"].default: m for m in getattr(inner, "__args__", ())}


_STRATEGY_SECTIONS: dict[str, dict[str, type[BaseModel]]] = {
    "optimizer": _union_members(OptimizerConfig),
    "encoder": _union_members(EncoderConfig),
    "constraints": _union_members(ConstraintConfig),
}
"""The run config's strategy sections: their members' config models by ``kind``."""

_UNION_TAGS: set[str] = {kind for members in _STRATEGY_SECTIONS.values() for kind in members}


def _switch_kinds(data: dict[str, Any], before: dict[str, Any], overrides: list[str]) -> None:
    """``--set section.kind=other`` switches the member: the section's options that
    came from the file (not from ``--set``) and that the new member does not have
    are dropped, so ``--set constraints.kind=repair`` on a penalty config means
    repair with its defaults. Options given with ``--set`` are kept (and checked)."""
    set_keys = [key_path(item.partition("=")[0]) for item in overrides]
    for section, members in _STRATEGY_SECTIONS.items():
        if [section, "kind"] not in set_keys or not isinstance(data.get(section), dict):
            continue
        new = members.get(data[section].get("kind"))
        if new is None or data[section].get("kind") == before.get(section):
            continue  # an unknown kind is reported by validation; the same kind keeps its options
        kept = {k[1] for k in set_keys if len(k) >= 2 and k[0] == section}
        for key in list(data[section]):
            if key not in new.model_fields and key not in kept:
                del data[section][key]


def load_config(
    path: Path | None = None, overrides: list[str] | None = None, base: dict[str, Any] | None = None
) -> RunConfig:
    """Build a RunConfig from a file (or ``base``, or the quickstart) plus overrides.

    Raises:
        ConfigError: one line naming the field and what is allowed.
    """
    import copy

    if path is not None:
        data = read_config_file(path)
    elif base is not None:
        data = copy.deepcopy(base)
    else:
        data = copy.deepcopy(QUICKSTART)
    overrides = list(overrides or [])
    # a strategy section without ``kind`` means the default member
    default_kind = {section: RunConfig.model_fields[section].default_factory().kind for section in _STRATEGY_SECTIONS}
    before = {s: data[s].get("kind", default_kind[s]) for s in _STRATEGY_SECTIONS if isinstance(data.get(s), dict)}
    apply_overrides(data, overrides)
    for section in _STRATEGY_SECTIONS:
        if isinstance(data.get(section), dict):
            data[section].setdefault("kind", default_kind[section])
    _switch_kinds(data, before, overrides)
    from coevo.config.checks import bool_for_number, check_encoder, check_terrains

    try:
        bool_for_number(data, RunConfig)
        config = RunConfig.model_validate(data)
        check_terrains(config.training)
        check_encoder(config)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err)) from None
    except ValueError as exc:  # the checks' one line, naming the field
        raise ConfigError(str(exc)) from None
    return config


def resolved(doc: dict[str, Any]) -> dict[str, Any]:
    """A config document as this version dumps it (``model_dump``): a checkpoint's
    from before a field was added gets that field's default, so a resume compares like
    with like; a document that does not validate is returned as it is."""
    try:
        return RunConfig.model_validate(doc).model_dump(mode="json")
    except ValidationError:
        return doc


def dump_config(config: RunConfig) -> str:
    """The resolved config as YAML (which, unlike TOML, keeps ``null``): feed it back
    with ``--config`` to reproduce the run."""
    import yaml

    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
