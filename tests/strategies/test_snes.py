"""SNES: the papers' defaults and update, per-gene step sizes, mirrored sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from coevo.strategies import SNES, SNESConfig, XNES, XNESConfig
from coevo.strategies.snes import default_learning_rate, snes_update
from coevo.strategies.xnes import utilities


def test_defaults_are_the_papers():
    opt = SNES(np.zeros(744), seed=0)
    assert opt.popsize == 23  # 4 + floor(3 ln 744)
    assert opt.eta_mu == 1.0
    assert opt.eta_sigma == pytest.approx((3 + math.log(744)) / (5 * math.sqrt(744)))
    assert default_learning_rate(744) == pytest.approx(0.0705, abs=1e-4)
    np.testing.assert_array_equal(opt.sigmas, np.full(744, 0.01))


def test_one_update_matches_the_papers_algorithm_written_out():
    rng = np.random.default_rng(3)
    d, lam = 5, 8
    mean, sigma = rng.normal(size=d), rng.uniform(0.5, 2, d)
    s = rng.standard_normal((lam, d))
    u = utilities(rng.normal(size=lam))
    m2, s2 = snes_update(mean, sigma, s, u, eta_mu=0.7, eta_sigma=0.3)
    for i in range(d):  # gene by gene, as Algorithm 2 is written
        g_mu = sum(u[k] * s[k, i] for k in range(lam))
        g_sigma = sum(u[k] * (s[k, i] ** 2 - 1) for k in range(lam))
        assert m2[i] == pytest.approx(mean[i] + 0.7 * sigma[i] * g_mu, rel=1e-12)
        assert s2[i] == pytest.approx(sigma[i] * math.exp(0.15 * g_sigma), rel=1e-12)


def test_step_sizes_follow_the_scales_of_the_genes():
    """On an axis-aligned ellipsoid with scales 1 .. 1000 the step sizes come out in the
    reverse order of the scales (what one shared σ, as xNES's without B, cannot do)."""
    scales = np.array([1.0, 10.0, 100.0, 1000.0])
    opt = SNES(np.ones(4), SNESConfig(sigma0=0.1), seed=0)
    for _ in range(300):
        X = opt.ask()
        opt.tell(X, np.sum((X * scales) ** 2, axis=1))
    assert np.all(np.diff(opt.sigmas) < 0), opt.sigmas
    assert opt.sigmas[0] / opt.sigmas[-1] > 100


def test_reaches_1e_8_on_the_sphere_in_20d():
    opt = SNES(np.full(20, 3.0), SNESConfig(sigma0=1.0), seed=1)
    best = np.inf
    for _ in range(3000):
        X = opt.ask()
        f = np.sum(X**2, axis=1)
        opt.tell(X, f)
        best = min(best, f.min())
        if best < 1e-8:
            break
    assert best < 1e-8


@pytest.mark.parametrize("cls, config", [(SNES, SNESConfig), (XNES, XNESConfig)])
def test_mirrored_samples_come_in_pairs_around_the_mean(cls, config):
    opt = cls(np.linspace(-1, 1, 7), config(sigma0=0.3, mirrored=True), seed=2)
    assert opt.popsize == 10  # 4 + floor(3 ln 7) = 9, rounded up to even
    X = opt.ask()
    np.testing.assert_allclose(X[0::2] + X[1::2], np.broadcast_to(2 * opt.mean, (5, 7)), atol=1e-12)
    assert not np.allclose(X[0::2], X[1::2])
    with pytest.raises(ValidationError, match="even popsize"):
        config(mirrored=True, popsize=9)


def test_a_modified_solution_enters_with_the_sample_that_would_have_made_it():
    a = SNES(np.zeros(4), SNESConfig(sigma0=0.5, popsize=6), seed=4)
    b = SNES(np.zeros(4), SNESConfig(sigma0=0.5, popsize=6), seed=4)
    Xa, Xb = a.ask(), b.ask()
    Xa[2] = Xb[2] = np.array([0.1, -0.2, 0.3, 0.0])  # "repaired"
    f = np.arange(6.0)
    a.tell(Xa, f)
    s = (Xb - 0.0) / 0.5
    m, sg = snes_update(np.zeros(4), np.full(4, 0.5), s, utilities(f), eta_mu=b.eta_mu, eta_sigma=b.eta_sigma)
    np.testing.assert_allclose(a.mean, m, rtol=1e-12)
    np.testing.assert_allclose(a.sigmas, sg, rtol=1e-12)
