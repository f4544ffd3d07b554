"""Partitioning (``coevo.run.partition``): when it is time, what the generalist takes,
and how the trainer's state moves on."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from coevo.run.archive import Archive, ArchiveEntry
from coevo.run.checkpoint import TrainerState
from coevo.config import PartitionConfig
from coevo.body.morphology import PARAM_NAMES
from coevo.run.partition import advance, choose

ON = PartitionConfig(enabled=True, patience=3)


def archive_with(scores: dict[str, float], phase: int = 0, since: int = 3) -> Archive:
    a = Archive()
    for p in range(phase + 1):
        a.offer(ArchiveEntry(index=-1, phase=p, generation=p, score=1.0,
                             scores=dict(scores), morphology=np.zeros(16), weights=np.zeros(728), genome=np.zeros(728)))
        if p < phase:
            a.close_phase(p, [], more=True)
    a.since_improvement = since
    return a


def test_not_time_yet():
    a = archive_with({"a": 1.0, "b": 2.0})
    assert choose(a, 0, ["a", "b"], PartitionConfig(enabled=False, patience=3)) is None
    assert choose(archive_with({"a": 1.0}, since=2), 0, ["a"], ON) is None  # patience not reached
    assert choose(a, 1, ["a", "b"], ON) is None  # no entry in this phase yet: nobody to own a partition
    assert choose(a, 0, ["a", "b"], ON) is not None


def test_the_generalist_takes_what_it_scores_at_least_mean_minus_std_on():
    scores = {"a": 10.0, "b": 0.0, "c": 5.0, "d": 1.0}
    a = archive_with(scores)
    before = json.dumps(a.to_json(list(PARAM_NAMES))), a.since_improvement
    v = np.array(list(scores.values()))
    thr = v.mean() - v.std()  # 4.0 - 3.94: only b is below
    taken = choose(a, 0, list(scores), ON)
    assert taken == [t for t, s in scores.items() if s >= thr] == ["a", "c", "d"]
    assert (json.dumps(a.to_json(list(PARAM_NAMES))), a.since_improvement) == before  # choosing changes nothing


def test_the_owner_is_the_phase_last_entry_and_only_remaining_environments_count():
    a = archive_with({"a": 0.0, "b": 10.0, "c": 9.0}, phase=1)
    a.offer(ArchiveEntry(index=-1, phase=1, generation=9, score=99.0, scores={"a": 10.0, "b": 0.0, "c": 9.0},
                         morphology=np.zeros(16), weights=np.zeros(728), genome=np.zeros(728)))
    a.since_improvement = 3
    assert choose(a, 1, ["a", "b", "c"], ON) == ["a", "c"]  # the newer entry's scores, not the first's
    assert choose(a, 1, ["a", "c"], ON) == ["a", "c"]  # mean − std over V as it is now: 9.5 − 0.5
    assert choose(a, 1, ["b", "c"], ON) == ["b", "c"]  # 4.5 − 4.5 = 0: a score at the threshold is taken


def test_non_finite_scores():
    a = archive_with({"a": 2.0, "b": math.nan, "c": -math.inf, "d": 4.0})
    assert choose(a, 0, ["a", "b", "c", "d"], ON) == ["a", "d"]  # the threshold of the finite ones; NaN, -inf stay
    b = archive_with({"a": math.nan, "b": -math.inf})
    assert choose(b, 0, ["a", "b"], ON) == ["b"]  # nothing finite: the threshold is −inf, which −inf meets
    c = archive_with({"a": math.nan, "b": math.nan})
    assert choose(c, 0, ["a", "b"], ON) == ["a", "b"]  # nothing taken by the threshold: the whole rest goes


def test_advance_moves_to_the_next_phase():
    st = TrainerState(generation=40, phase=2, phase_generation=17, train_envs=["a", "b", "c"], val_envs=["a", "b", "c"])
    assert advance(st, ["b"])
    assert (st.train_envs, st.val_envs, st.phase, st.phase_generation) == (["a", "c"], ["a", "c"], 3, 0)
    assert st.generation == 40 and not st.finished


@pytest.mark.parametrize("train, val", [(["a", "b"], ["a", "b"]), (["x"], ["a", "b"]), (["a", "x"], ["a", "b"])])
def test_advance_finishes_the_run_when_e_or_v_is_empty(train, val):
    st = TrainerState(phase=1, phase_generation=5, train_envs=list(train), val_envs=list(val))
    assert not advance(st, ["a", "b"])
    assert st.finished and st.stop_reason == "partitioned" and st.phase == 1 and st.phase_generation == 5
