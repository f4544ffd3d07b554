"""coevo.config: switching a strategy's kind with --set."""

from __future__ import annotations

from pathlib import Path

import pytest

from coevo.config import ConfigError, load_config

STUDY = Path(__file__).parent.parent / "examples" / "study.toml"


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
