"""Every registered optimizer: the shared ask/tell contract, non-finite values as
the worst, reproducible seeding, and a plain-data state that resumes bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pydantic import TypeAdapter

from coevo.registry import UnknownNameError
from coevo.strategies import (
    OPTIMIZERS,
    Optimizer,
    OptimizerConfig,
    from_config,
    from_state,
    load_state,
    make_optimizer,
    save_state,
)

DIM = 6
NAMES = OPTIMIZERS.names()


def f(X):
    return np.sum((X - 0.3) ** 2 * np.arange(1, X.shape[1] + 1), axis=1)


def build(name, seed=0, **kw):
    return make_optimizer(name, np.linspace(-1, 1, DIM), 0.5, seed=seed, **kw)


def run(opt, generations):
    """Drive ``opt`` for some generations; return the solutions it asked."""
    asked = []
    for _ in range(generations):
        X = opt.ask()
        asked.append(X)
        opt.tell(X, f(X))
    return asked


def test_registry_holds_xnes_and_cmaes_with_descriptions():
    assert {"xnes", "cmaes"} <= set(NAMES)
    for entry in OPTIMIZERS.entries():
        assert issubclass(entry.member, Optimizer) and entry.member.kind == entry.name
        assert entry.description and "\n" not in entry.description
    with pytest.raises(UnknownNameError, match="known: cmaes, snes, xnes"):
        make_optimizer("nes", np.zeros(2), 1.0, seed=0)


@pytest.mark.parametrize("name", NAMES)
def test_ask_tell_contract(name):
    opt = build(name, popsize=8)
    assert (opt.dim, opt.popsize, opt.generation, opt.evaluations) == (DIM, 8, 0, 0)
    np.testing.assert_array_equal(opt.mean, np.linspace(-1, 1, DIM))
    assert opt.sigma == 0.5 and opt.best_x is None and opt.best_f == np.inf
    X = opt.ask()
    assert X.shape == (8, DIM) and X.dtype == np.float64
    assert len({row.tobytes() for row in X}) == 8
    with pytest.raises(RuntimeError):
        opt.ask()  # twice without tell
    with pytest.raises(ValueError):
        opt.tell(X[:-1], f(X[:-1]))  # not popsize rows
    with pytest.raises(ValueError):
        opt.tell(np.where(X > 0, np.nan, X), f(X))  # non-finite solutions
    with pytest.raises(RuntimeError):
        opt.state_dict()  # mid-generation
    values = f(X)
    opt.tell(X, values)
    assert (opt.generation, opt.evaluations) == (1, 8)
    assert opt.best_f == values.min() and np.array_equal(opt.best_x, X[values.argmin()])
    with pytest.raises(RuntimeError):
        opt.tell(X, values)  # no pending ask
    run(opt, 40)
    assert opt.best_f < values.min()  # it minimises
    assert opt.stop() is None


@pytest.mark.parametrize("name", NAMES)
def test_non_finite_values_count_as_the_worst(name):
    """NaN, +inf and -inf rank like the worst finite value (tied): the optimizer
    then continues exactly as if they had been a large finite value."""
    with_nonfinite, with_large = build(name, seed=4), build(name, seed=4)
    with_small = build(name, seed=4)
    bad = [1, 4, 6]
    X = with_nonfinite.ask()
    assert np.array_equal(X, with_large.ask()) and np.array_equal(X, with_small.ask())
    values = f(X)
    nonfinite, large, small = values.copy(), values.copy(), values.copy()
    nonfinite[bad] = [np.nan, np.inf, -np.inf]
    large[bad] = 1e12
    small[bad] = -1e12
    with_nonfinite.tell(X, nonfinite)
    with_large.tell(X, large)
    with_small.tell(X, small)
    assert with_nonfinite.best_f == np.delete(values, bad).min()  # -inf is not a best
    X1 = with_nonfinite.ask()
    np.testing.assert_array_equal(X1, with_large.ask())
    assert not np.array_equal(X1, with_small.ask())  # the test can tell best from worst
    # a generation of nothing but non-finite values is survivable
    with_nonfinite.tell(X1, np.full(len(X1), np.nan))
    assert np.isfinite(with_nonfinite.ask()).all()


@pytest.mark.parametrize("name", NAMES)
def test_learns_from_modified_solutions(name):
    """A told row may differ from the asked one (a repaired genome): the member
    learns from what it is told, and best-so-far records the told row."""
    as_asked, modified = build(name, seed=5), build(name, seed=5)
    X = as_asked.ask()
    assert np.array_equal(X, modified.ask())
    as_asked.tell(X, f(X))
    Y = X.copy()
    Y[2] = np.clip(Y[2], -0.2, 0.2)  # a repair: into the bounds [-0.2, 0.2]
    assert not np.array_equal(Y[2], X[2])
    modified.tell(Y, f(Y))
    assert modified.best_f == f(Y).min() and np.array_equal(modified.best_x, Y[f(Y).argmin()])
    assert not np.array_equal(modified.mean, as_asked.mean)


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_solutions(name):
    a, b, c = run(build(name, seed=9), 5), run(build(name, seed=9), 5), run(build(name, seed=10), 5)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])
    ss = np.random.SeedSequence(9)
    d, e = run(build(name, seed=ss), 3), run(build(name, seed=np.random.SeedSequence(9)), 3)
    assert all(np.array_equal(x, y) for x, y in zip(d, e))


@pytest.mark.parametrize("suffix", [".npz", ".json"])
@pytest.mark.parametrize("at_generation", [0, 7])
@pytest.mark.parametrize("name", NAMES)
def test_state_round_trip_resumes_bit_for_bit(tmp_path, name, at_generation, suffix):
    uninterrupted = build(name, seed=2)
    expected = run(uninterrupted, at_generation + 12)

    first = build(name, seed=2)
    run(first, at_generation)
    state = first.state_dict()
    for key, value in state.items():  # plain data only
        assert isinstance(key, str)
        assert isinstance(value, (np.ndarray, float, int, str)), (key, type(value))
        if isinstance(value, np.ndarray):
            assert value.dtype.kind in "biuf", key
    save_state(tmp_path / f"s{suffix}", state)
    if suffix == ".json":
        assert set(json.loads((tmp_path / "s.json").read_text())) == set(state)
    else:
        with np.load(tmp_path / "s.npz", allow_pickle=False) as data:
            assert set(data.files) == set(state)
    resumed = from_state(load_state(tmp_path / f"s{suffix}"))
    assert type(resumed) is type(first)
    assert (resumed.generation, resumed.evaluations) == (first.generation, first.evaluations)
    assert resumed.best_f == first.best_f
    rest = run(resumed, 12)
    for x, y in zip(expected[at_generation:], rest):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(resumed.mean, uninterrupted.mean)
    assert resumed.sigma == uninterrupted.sigma
    assert resumed.best_f == uninterrupted.best_f
    np.testing.assert_array_equal(resumed.best_x, uninterrupted.best_x)


@pytest.mark.parametrize("name", NAMES)
def test_built_from_a_run_config_entry(name):
    config = TypeAdapter(OptimizerConfig).validate_python({"kind": name, "popsize": 9})
    assert config.sigma0 == 0.01  # the study's default
    opt = from_config(config, np.zeros(DIM), seed=1)
    assert opt.kind == name and opt.popsize == 9 and opt.sigma == 0.01
    with pytest.raises(ValueError):
        build(name, no_such_option=1)
