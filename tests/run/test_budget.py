"""What ends a run (``coevo.run.budget``): each limit, their order, a recorded finish
after an extension, and the progress fraction."""

from __future__ import annotations

import pytest

from coevo.run.budget import LIMITS, exhausted, exhausted_unfinished, fraction_done
from coevo.run.checkpoint import TrainerState
from coevo.config import BudgetConfig

NONE = dict(generations=None, evaluations=None, env_steps=None, wall_time_s=None)


@pytest.mark.parametrize("limit, spent, reason", LIMITS)
def test_each_limit_ends_the_run_once_reached(limit: str, spent: str, reason: str):
    b = BudgetConfig(**{**NONE, limit: 10})
    st = TrainerState()
    setattr(st, spent, 9)
    assert exhausted(b, st) is None
    setattr(st, spent, 10)
    assert exhausted(b, st) == reason
    setattr(st, spent, 11)
    assert exhausted(b, st) == reason


def test_unset_limits_never_end_a_run():
    b = BudgetConfig(**{**NONE, "generations": 5})
    st = TrainerState(generation=1, evaluations=10**12, env_steps=10**12, wall_s=1e9)
    assert exhausted(b, st) is None


def test_the_first_limit_in_order_names_the_stop():
    b = BudgetConfig(generations=3, evaluations=5, env_steps=7, wall_time_s=1.0)
    st = TrainerState(generation=3, evaluations=5, env_steps=7, wall_s=2.0)
    assert exhausted(b, st) == "generations"
    st.generation = 2
    assert exhausted(b, st) == "evaluations"
    st.evaluations = 4
    assert exhausted(b, st) == "env_steps"
    st.env_steps = 6
    assert exhausted(b, st) == "wall_time"


def test_a_partitioned_run_stays_finished_whatever_the_budget():
    b = BudgetConfig(generations=100)
    done = TrainerState(generation=10, finished=True, stop_reason="partitioned")
    assert exhausted(b, done) is None and exhausted_unfinished(b, done) == "partitioned"
    by_budget = TrainerState(generation=10, finished=True, stop_reason="generations")
    assert exhausted_unfinished(b, by_budget) is None  # extended: the run goes on
    assert exhausted_unfinished(BudgetConfig(generations=10), by_budget) == "generations"


def test_fraction_done_follows_the_nearest_limit():
    st = TrainerState(generation=25, env_steps=900)
    assert fraction_done(BudgetConfig(generations=100), st) == 0.25
    assert fraction_done(BudgetConfig(generations=100, env_steps=1000), st) == 0.9
    assert fraction_done(BudgetConfig(generations=10), st) == 1.0  # past a limit: capped
