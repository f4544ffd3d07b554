"""coevo.config: switching a strategy's kind with --set; the env section as typed settings."""

from __future__ import annotations

from pathlib import Path

import pytest

from coevo.body.ant_settings import AntSettings
from coevo.config import ConfigError, load_config, resolved

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "examples" / "study.toml"


def test_set_kind_switches_the_member_and_drops_the_files_options():
    study = load_config(STUDY)
    assert study.constraints.kind == "penalty" and study.constraints.alpha == 100.0
    repair = load_config(STUDY, ["constraints.kind=repair"])
    assert repair.constraints == type(repair.constraints)()  # repair with its defaults
    # what both members have comes along: the study's sigma0 and popsize for CMA-ES
    cma = load_config(STUDY, ["optimizer.kind=cmaes"])
    assert cma.optimizer.kind == "cmaes"
    assert (cma.optimizer.sigma0, cma.optimizer.popsize) == (study.optimizer.sigma0, study.optimizer.popsize)


def test_options_given_with_set_are_kept_and_checked():
    r = load_config(STUDY, ["constraints.kind=repair", "constraints.method=reflect"])
    assert r.constraints.method == "reflect"
    with pytest.raises(ConfigError, match=r"^constraints\.alpha: unknown key"):
        load_config(STUDY, ["constraints.kind=repair", "constraints.alpha=3"])
    # the same kind keeps the file's options
    p = load_config(STUDY, ["constraints.kind=penalty", "constraints.rate=1.1"])
    assert (p.constraints.alpha, p.constraints.rate) == (100.0, 1.1)
    with pytest.raises(ConfigError, match="constraints"):
        load_config(STUDY, ["constraints.kind=lagrange"])


def test_the_env_section_is_ant_settings_with_the_studys_defaults():
    env = load_config(STUDY).env
    s = env.settings()
    assert type(s) is AntSettings and s.model_dump() == {k: getattr(env, k) for k in AntSettings.model_fields}
    assert (s.contact_cost_weight, s.healthy_reward, s.terminate_when_unhealthy) == (0.0, 0.0, False)
    assert (s.stall_window, s.flip_threshold) == (300, -0.75)  # the study's, not Ant-v5's None
    assert s.frame_skip == AntSettings().frame_skip  # a field the section did not declare before
    assert load_config(STUDY, ["env.frame_skip=4"]).env.settings().frame_skip == 4
    with pytest.raises(ConfigError, match=r"^env\.include_cfrc_ext_in_observation: must be False"):
        load_config(STUDY, ["env.include_cfrc_ext_in_observation=true"])
    with pytest.raises(ConfigError, match=r"^env\.healthy_z_range: must be \(low, high\)"):
        load_config(STUDY, ["env.healthy_z_range=[1,0]"])


def test_a_checkpoints_config_from_before_the_new_env_keys_resolves_to_todays():
    now = load_config(STUDY).model_dump(mode="json")
    before = {**now, "env": {k: v for k, v in now["env"].items() if k not in ("frame_skip", "spawn_margin", "main_body")}}
    assert before != now and resolved(before) == now
    assert resolved({"env": {"bogus": 1}}) == {"env": {"bogus": 1}}  # not a config: left as it is


def test_committed_caches_keep_their_keys():
    """The cache key's env part is the same JSON as before the env section was typed."""
    import json

    from coevo.evaluation.cache import settings_key

    doc = json.loads((ROOT / "docs" / "walker-s0" / "evaluation.json").read_text())
    assert settings_key(load_config(None).env.settings()) == doc["key"]["env_kwargs"]  # the quickstart's run
    assert list(settings_key(AntSettings())) == list(doc["key"]["env_kwargs"])  # same keys, same order
    assert settings_key(AntSettings(frame_skip=4))["frame_skip"] == 4  # a field set off its default is keyed
