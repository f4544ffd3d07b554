"""The pycma CMA-ES adapter: the same solutions as pycma driven directly with the
same seed, no global RNG use, quiet, and a plain-data resume that pycma's own
termination criteria cannot tell from an uninterrupted run."""

from __future__ import annotations

import os

import cma
import numpy as np
import pytest

from coevo.strategies import from_state, load_state, make_optimizer, save_state
from coevo.strategies.cmaes import CMAESConfig, pycma_options, pycma_seed


def ellipsoid(X):
    d = X.shape[1]
    return X**2 @ (1e6 ** (np.arange(d) / max(d - 1, 1)))


@pytest.fixture
def global_numpy_rng_restored():
    state = np.random.get_state()
    yield
    np.random.set_state(state)


@pytest.mark.parametrize("popsize", [None, 14])
def test_same_solutions_as_driving_pycma_directly_with_the_same_seed(global_numpy_rng_restored, popsize):
    d, seed = 7, 42
    opt = make_optimizer("cmaes", np.ones(d), 0.5, seed=seed, popsize=popsize)
    # pycma with its own seed option: it seeds numpy's global RandomState and draws from it
    es = cma.CMAEvolutionStrategy(np.ones(d), 0.5, dict(pycma_options(opt.config), seed=pycma_seed(seed)))
    assert opt.popsize == es.popsize == (popsize or 4 + int(3 * np.log(d)))
    for generation in range(80):
        X, Y = opt.ask(), np.asarray(es.ask())
        assert np.array_equal(X, Y), f"generation {generation}"
        if generation % 10 == 3:  # now and then a repaired solution, told instead of the asked one
            X[0] = Y[0] = np.clip(X[0], -0.5, 0.5)
        values = ellipsoid(X)
        opt.tell(X, values)
        es.tell(list(Y), values.tolist())
    assert opt.sigma == es.sigma and np.array_equal(opt.mean, es.mean)


def test_the_adapter_leaves_numpys_global_rng_alone(global_numpy_rng_restored):
    np.random.seed(7)
    expected = np.random.RandomState(7).rand(3)
    opt = make_optimizer("cmaes", np.zeros(5), 1.0, seed=3)
    for _ in range(5):
        X = opt.ask()
        opt.tell(X, ellipsoid(X))
    np.testing.assert_array_equal(np.random.rand(3), expected)


def test_pycma_seed_is_deterministic_and_never_zero():
    seeds = [pycma_seed(s) for s in range(2000)]
    assert all(1 <= s < 2**32 for s in seeds)
    assert len(set(seeds)) == len(seeds)
    assert pycma_seed(5) == pycma_seed(5) == pycma_seed(np.random.SeedSequence(5))
    child = np.random.SeedSequence(5).spawn(1)[0]
    assert pycma_seed(child) != pycma_seed(5)


def test_quiet_and_writes_no_files(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    opt = make_optimizer("cmaes", np.ones(4), 1.0, seed=0)
    for _ in range(30):
        X = opt.ask()
        values = ellipsoid(X)
        values[0] = np.nan  # a non-finite value is handled before pycma could warn about it
        opt.tell(X, values)
    opt.stop()
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")
    assert os.listdir(tmp_path) == []


def test_adapter_manages_seeding_and_output_options():
    with pytest.raises(ValueError, match="seed"):
        CMAESConfig(options={"seed": 1})
    with pytest.raises(ValueError, match="verb_log"):
        CMAESConfig(options={"verb_log": 1})


@pytest.mark.parametrize("options", [{}, {"CMA_diagonal": True}], ids=["full", "diagonal"])
def test_resumed_run_stops_where_the_uninterrupted_one_does(tmp_path, options):
    """Resume from a JSON file mid-run: every later solution is identical, and
    pycma's termination criteria (which read its fitness history) fire at the
    same generation for the same reason."""
    def run(opt, until):
        while opt.generation < until and not opt.stop():
            X = opt.ask()
            opt.tell(X, ellipsoid(X))
        return opt

    build = lambda: make_optimizer("cmaes", np.ones(5), 1.0, seed=11, options=options)
    whole = run(build(), 5000)
    assert whole.stop() and whole.generation < 5000

    half = run(build(), whole.generation // 2)
    save_state(tmp_path / "state.json", half.state_dict())
    resumed = run(from_state(load_state(tmp_path / "state.json")), 5000)
    assert resumed.generation == whole.generation
    assert resumed.stop() == whole.stop()
    assert np.array_equal(resumed.mean, whole.mean) and resumed.sigma == whole.sigma
    assert np.array_equal(resumed.es.C, whole.es.C)
    assert resumed.best_f == whole.best_f and np.array_equal(resumed.best_x, whole.best_x)


@pytest.mark.parametrize("options, suffix", [({}, ".npz"), ({}, ".json"), ({"CMA_diagonal": True}, ".npz")],
                         ids=["full-npz", "full-json", "diagonal-npz"])
def test_resume_keeps_tpas_pending_mean_shift_samples(tmp_path, options, suffix):
    """From d = 300 (the Ant's genome: 744) pycma adapts σ by TPA, whose tell
    prepares the next ask's first two samples (± the mean shift); a resume keeps
    them, so every later solution is the uninterrupted run's, bit for bit."""
    d = 300

    def run(opt, until, asked):
        while opt.generation < until:
            X = opt.ask()
            asked.append(X)
            opt.tell(X, ellipsoid(X))
        return opt

    build = lambda: make_optimizer("cmaes", np.ones(d), 0.5, seed=5, options=options)
    assert type(build().es.adapt_sigma).__name__ == "CMAAdaptSigmaTPA"
    whole_asked: list = []
    whole = run(build(), 12, whole_asked)
    half = run(build(), 5, [])
    assert len(half.es.pop_injection_directions) >= 2
    save_state(tmp_path / f"state{suffix}", half.state_dict())
    resumed_asked: list = []
    resumed = run(from_state(load_state(tmp_path / f"state{suffix}")), 12, resumed_asked)
    for k, (a, b) in enumerate(zip(whole_asked[5:], resumed_asked)):
        assert np.array_equal(a, b), f"generation {5 + k}"
    assert np.array_equal(resumed.mean, whole.mean) and resumed.sigma == whole.sigma
