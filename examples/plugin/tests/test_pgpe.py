"""PGPE: symmetric pairs around the mean, a σ per parameter that follows the
scale of the problem, and a state that continues bit for bit."""

import numpy as np
import pytest

import coevo_example  # noqa: F401  (registers the members)
from coevo.strategies import OPTIMIZERS, from_state, make_optimizer
from coevo_example.pgpe import PGPE, PGPEConfig, pgpe_update


def ellipsoid(x: np.ndarray) -> np.ndarray:
    return (x**2 * np.logspace(0, 3, x.shape[1])).sum(axis=1)


def test_registered_and_built_by_the_family():
    assert OPTIMIZERS.get("pgpe") is PGPE
    opt = OPTIMIZERS.build({"kind": "pgpe", "sigma0": 0.5}, np.zeros(5), seed=0)
    assert isinstance(opt, PGPE) and opt.popsize % 2 == 0 and opt.sigma == pytest.approx(0.5)


def test_samples_come_in_symmetric_pairs():
    opt = make_optimizer("pgpe", np.arange(6.0), 0.3, seed=1, popsize=8)
    X = opt.ask()
    assert np.allclose((X[0::2] + X[1::2]) / 2, np.arange(6.0), atol=1e-12)
    assert not np.allclose(X[0::2], X[1::2])


def test_minimises_an_ellipsoid_with_a_sigma_per_scale():
    opt = PGPE(np.full(10, 3.0), PGPEConfig(sigma0=1.0, popsize=20), seed=2)
    start = ellipsoid(opt.mean[None])[0]
    for _ in range(300):
        X = opt.ask()
        opt.tell(X, ellipsoid(X))
    assert ellipsoid(opt.mean[None])[0] < 1e-3 * start
    assert opt.sigmas[-1] < opt.sigmas[0] / 5  # the steep axis (x1000) has the smaller σ


def test_update_moves_towards_the_better_of_a_pair():
    eps = np.array([[1.0, 0.0]])
    mean, sigma = pgpe_update(np.zeros(2), np.ones(2), eps, np.array([2.0]), np.array([0.0]), 1.0,
                              alpha_mu=0.2, alpha_sigma=0.1)
    assert mean[0] > 0 and mean[1] == 0  # towards θ⁺, the better one
    same, _ = pgpe_update(np.zeros(2), np.ones(2), eps, np.array([1.0]), np.array([1.0]), 1.0,
                          alpha_mu=0.2, alpha_sigma=0.1)
    assert np.array_equal(same, np.zeros(2))  # equal rewards: no step


def test_state_continues_bit_for_bit():
    a = make_optimizer("pgpe", np.ones(4), 0.2, seed=5)
    for _ in range(3):
        X = a.ask()
        a.tell(X, ellipsoid(X))
    b = from_state(a.state_dict())
    for _ in range(3):
        Xa, Xb = a.ask(), b.ask()
        assert np.array_equal(Xa, Xb)
        a.tell(Xa, ellipsoid(Xa))
        b.tell(Xb, ellipsoid(Xb))
    assert np.array_equal(a.mean, b.mean) and np.array_equal(a.sigmas, b.sigmas) and a.baseline == b.baseline


def test_odd_popsize_is_refused():
    with pytest.raises(ValueError, match="even popsize"):
        PGPEConfig(popsize=7)
