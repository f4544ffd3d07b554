"""A body MuJoCo cannot compile costs that individual its fitness on every backend, never the run."""

from __future__ import annotations

import numpy as np
import pytest

from coevo.evaluation.contract import INVALID_MODEL, Job
from coevo.evaluation.pool import LocalEvaluator
from coevo.body.morphology import DEFAULT_MORPHOLOGY


@pytest.mark.parametrize("backend", ["process", "batch", "batch-threads"])
def test_uncompilable_body_scores_minus_inf_and_others_run(backend):
    from coevo.evaluation.backends import make_evaluator

    thin = np.array(DEFAULT_MORPHOLOGY)
    thin[[0, 1]] = 1e-7  # MuJoCo: "fromto points too close" / mass below mjMINVAL
    w = np.random.default_rng(0).uniform(-0.1, 0.1, 728)
    jobs = [Job(thin, w, "flat", 1, max_steps=20), Job(np.array(DEFAULT_MORPHOLOGY), w, "flat", 1, max_steps=20)]
    with make_evaluator(backend, 2) as ev:  # the batch backend: each job on its own worker process
        bad, good = ev.map(jobs)
    assert bad.reason == INVALID_MODEL and bad.total_return == -np.inf and bad.steps == 0
    assert good.steps == 20 and np.isfinite(good.total_return)
    # the good episode is the same on both paths
    assert good == LocalEvaluator(1).map(jobs[1:])[0]
