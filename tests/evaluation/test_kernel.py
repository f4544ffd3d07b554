"""The compiled per-step bookkeeping agrees with ``coevo.physics`` bit for bit.

tests/evaluation/test_batch.py checks whole episodes against the Gymnasium
environment; this checks the kernel's pieces on inputs episodes rarely reach
(non-finite values, ties at thresholds, every reason at once)."""

from __future__ import annotations

import numpy as np

from coevo import physics
from coevo.evaluation import kernel


def test_up_z_is_physics_up_z_bit_for_bit():
    rng = np.random.default_rng(3)
    q = np.zeros((20000, 7))
    q[:, 3:7] = rng.normal(0, 1, (20000, 4)) * rng.choice([1e-3, 1.0, 1e3], (20000, 1))
    q[:10, 3:7] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1], [-0.0, 0, 0, 0], [np.nan, 0, 0, 1],
                   [np.inf, 0, 0, 0], [1e-200, 1e-200, 0, 0], [1e200, 0, 0, 0], [0.5] * 4, [-1, 2, -3, 4]]
    want = physics.up_z(q)
    got = np.array([kernel.up_z(*row[3:7]) for row in q])
    assert np.array_equal(got, want, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(want))


def _reference_step(st, k, s, half, exact_contacts, survive_term):
    """``advance``'s contract written with physics's numpy functions (the pre-kernel code)."""
    run = st["active"].copy()
    qv = st["qv"]
    q = qv[:, :15]
    forward = (st["x_after"] - st["x_before"]) / st["dt"] * s.forward_reward_weight
    reward = (forward + st["survive"]) - (st["ctrl_cost"] + st["contact"])
    blown = physics.non_finite(q, qv[:, 15:], reward, physics.instability(st["warn"])) | st["error"]
    flags = {"non_finite": blown & run, "edge": physics.off_edge(q, half) & run,
             "unhealthy": ~st["healthy"] & run if s.terminate_when_unhealthy else np.zeros_like(run),
             "flipped": physics.flipped(q, s) & run}
    w1 = s.stall_window + 1
    st["x_hist"][run, k % w1] = q[run, 0]
    flags["stalled"] = physics.stalled(q[:, 0], st["x_hist"][:, (k + 1) % w1], k, s) & run
    ended = np.zeros_like(run)
    for f in flags.values():
        ended |= f
    reason = physics.termination_reason(flags)
    good = run & ~blown
    st["steps"] += run
    st["total"][good] += reward[good]
    st["terms"][0, good] += forward[good]
    st["terms"][1, good] -= st["ctrl_cost"][good]
    if exact_contacts:
        st["terms"][2, good] -= st["contact"][good]
    if survive_term:
        st["terms"][3, good] += st["survive"][good]
    st["final_x"][good] = q[good, 0]
    st["obs"][good] = qv[good, 2:]
    st["x_before"][run] = st["x_after"][run]
    if k >= st["max_steps"]:
        reason[run & ~ended] = physics.TIME_LIMIT
        ended |= run
    st["reason"][ended] = reason[ended]
    st["active"] &= ~ended
    return int(ended.sum())


def _state(rng, n):
    qv = rng.normal(0, 1, (n, 29))
    qv[:, 0] *= 3
    qv[rng.random(n) < 0.05, rng.integers(0, 29)] = np.nan
    qv[rng.random(n) < 0.02, 5] = np.inf
    warn = (rng.random((n, 3)) < 0.02).astype(np.int32)
    return {
        "active": rng.random(n) < 0.9, "steps": rng.integers(0, 50, n), "qv": qv,
        "x_after": qv[:, 0] + rng.normal(0, 0.01, n), "x_before": qv[:, 0].copy(),
        "ctrl_cost": rng.random(n), "contact": rng.random(n) * rng.choice([0.0, 1.0]),
        "survive": rng.choice([-0.0, 0.0, 1.0], n), "warn": warn, "error": rng.random(n) < 0.03,
        "healthy": rng.random(n) < 0.9, "x_hist": rng.normal(0, 3, (n, 8)) + rng.choice([0.0, 1e-3], (n, 1)),
        "total": rng.normal(0, 10, n), "terms": rng.normal(0, 10, (4, n)), "final_x": rng.normal(0, 1, n),
        "obs": np.zeros((n, 27)), "dt": 0.05, "max_steps": 60,
    }


def test_advance_is_the_numpy_bookkeeping():
    rng = np.random.default_rng(11)
    n = 400
    seen: set[str] = set()
    for trial in range(12):
        s = physics.AntSettings(stall_window=7, stall_distance=0.5, flip_threshold=-0.3 + 0.1 * (trial % 3),
                                terminate_when_unhealthy=bool(trial % 2), forward_reward_weight=(1.0, 0.7)[trial % 2])
        half = (2.5, 3.0)
        exact_contacts, survive_term = bool(trial % 4 < 2), bool(trial % 3 == 0)
        k = (3, 7, 8, 60)[trial % 4]  # before, at and after the stall window; the time limit
        want = _state(rng, n)
        want["reason"] = np.full(n, "", dtype=object)
        got = {key: v.copy() if isinstance(v, np.ndarray) else v for key, v in want.items()}
        got["code"] = np.zeros(n, dtype=np.int8)
        run0 = want["active"].copy()
        ended_want = _reference_step(want, k, s, half, exact_contacts, survive_term)
        ended = kernel.advance(
            got["active"], got["steps"], got["code"], got["qv"], got["x_after"], got["x_before"],
            got["ctrl_cost"], got["contact"], got["survive"], got["warn"], got["error"], got["healthy"],
            np.full(n, half[0]), np.full(n, half[1]), got["x_hist"], got["total"], got["terms"], got["final_x"],
            got["obs"], k, got["dt"], s.forward_reward_weight, got["max_steps"], s.stall_window,
            s.stall_distance, s.flip_threshold, True, s.terminate_when_unhealthy, True, exact_contacts,
            survive_term,
        )
        assert ended == ended_want
        reasons = np.array([kernel.REASONS[c] for c in got["code"]], dtype=object)
        assert (reasons == want["reason"]).all()
        seen |= set(want["reason"])
        for key in ("active", "steps", "x_before", "total", "terms", "final_x", "obs"):
            assert np.array_equal(got[key], want[key], equal_nan=True), (trial, key)
            if got[key].dtype.kind == "f":
                assert np.array_equal(np.signbit(got[key]), np.signbit(want[key])), (trial, key)
        assert np.array_equal(got["x_hist"][run0], want["x_hist"][run0]), trial
    assert seen == {"", *physics.TERMINATION_REASONS, physics.TIME_LIMIT}


def test_kernel_compiles_without_a_writable_cache():
    """No writable numba cache location (a read-only install, no home): compiled per process instead."""
    import subprocess
    import sys

    code = ("from numba.core import caching\n"
            "caching.CacheImpl._locator_classes = []\n"  # what numba has when nothing is writable
            "from coevo.evaluation import kernel\n"
            "assert kernel.up_z(0.0, 1.0, 0.0, 0.0) == -1.0\n"
            "assert type(kernel.advance._cache).__name__ == 'NullCache'\n")  # not cached, still compiled
    subprocess.run([sys.executable, "-c", code], check=True)
