"""The compiled per-step bookkeeping agrees with ``coevo.body.reward`` run in Python, bit for bit.

tests/evaluation/test_batch.py checks whole episodes against the Gymnasium
environment; this checks the kernel's pieces on inputs episodes rarely reach
(non-finite values, ties at thresholds, every reason at once)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
from clihelpers import coevo

from coevo.body import physics, reward
from coevo.evaluation import backends, kernel


def test_up_z_compiled_is_up_z_in_python_bit_for_bit():
    rng = np.random.default_rng(3)
    q = rng.normal(0, 1, (20000, 4)) * rng.choice([1e-3, 1.0, 1e3], (20000, 1))
    q[:10] = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1], [-0.0, 0, 0, 0], [np.nan, 0, 0, 1],
              [np.inf, 0, 0, 0], [1e-200, 1e-200, 0, 0], [1e200, 0, 0, 0], [0.5] * 4, [-1, 2, -3, 4]]
    with np.errstate(all="ignore"):
        want = np.array([reward.up_z(*row) for row in q])  # numpy scalars, as the environment passes them
    got = np.array([kernel.up_z(*row) for row in q])
    assert np.array_equal(got, want, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(want))
    # the sums left to right: another order gives other bits on some rows
    with np.errstate(all="ignore"):
        other = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2) / (q[:, 0] ** 2 + (q[:, 1] ** 2 + (q[:, 2] ** 2 + q[:, 3] ** 2)))
    assert not np.array_equal(other[10:], want[10:])


def _reference_step(st, k, s, half, exact_contacts, survive_term):
    """``advance``'s contract run in Python, row by row, with ``coevo.body.reward``'s
    functions as the environment calls them (numpy scalars, numpy's arithmetic)."""
    run = st["active"].copy()
    qv = st["qv"]
    w1 = s.stall_window + 1
    ended = 0
    for i in np.flatnonzero(run):
        st["steps"][i] += 1
        q = qv[i]
        forward = reward.forward_reward(reward.velocity(st["x_before"][i], st["x_after"][i], st["dt"]),
                                        s.forward_reward_weight)
        r = reward.total_reward(forward, st["survive"][i], st["ctrl_cost"][i], st["contact"][i])
        unstable = bool(physics.instability(st["warn"][i:i + 1])[0]) or bool(st["error"][i])
        is_blown = reward.blown(bool(np.isfinite(q).all()), r, unstable)
        st["x_hist"][i, k % w1] = q[0]
        code = reward.end_code(
            is_blown, reward.off_edge(q[0], q[1], *half), s.terminate_when_unhealthy and not st["healthy"][i],
            reward.flipped(reward.up_z(*q[3:7]), s.flip_threshold),
            reward.stalled(q[0], st["x_hist"][i, (k + 1) % w1], k, s.stall_window, s.stall_distance))
        if not is_blown:
            st["total"][i] += r
            st["terms"][0, i] += forward
            st["terms"][1, i] -= st["ctrl_cost"][i]
            if exact_contacts:
                st["terms"][2, i] -= st["contact"][i]
            if survive_term:
                st["terms"][3, i] += st["survive"][i]
            st["final_x"][i] = q[0]
            st["obs"][i] = q[2:]
        st["x_before"][i] = st["x_after"][i]
        if code == reward.RUNNING and k >= st["max_steps"]:
            code = reward.TIME_LIMIT_CODE
        if code != reward.RUNNING:
            st["reason"][i] = reward.REASONS[code]
            st["active"][i] = False
            ended += 1
    return ended


def _reference_by_step(st, s, half, exact_contacts, survive_term):
    """``_reference_step`` once per step number among the running rows: ``advance``
    takes each row's step from its own count (episodes moved between batches
    carry theirs), so rows at different steps share a call."""
    active = st["active"].copy()
    step = st["steps"] + 1  # each row's, before any group's call counts it
    ended = 0
    for k in np.unique(step[active]):
        group = active & (step == k)
        st["active"] = group.copy()
        ended += _reference_step(st, int(k), s, half, exact_contacts, survive_term)
        active = (active & ~group) | st["active"]
    st["active"] = active
    return ended


def _state(rng, n):
    qv = rng.normal(0, 1, (n, 29))
    qv[:, 0] *= 3
    qv[rng.random(n) < 0.05, rng.integers(0, 29)] = np.nan
    qv[rng.random(n) < 0.02, 5] = np.inf
    warn = (rng.random((n, 3)) < 0.02).astype(np.int32)
    return {
        "active": rng.random(n) < 0.9, "steps": rng.choice([2, 6, 7, 59], n), "qv": qv,
        "x_after": qv[:, 0] + rng.normal(0, 0.01, n), "x_before": qv[:, 0].copy(),
        "ctrl_cost": rng.random(n), "contact": rng.random(n) * rng.choice([0.0, 1.0]),
        "survive": rng.choice([-0.0, 0.0, 1.0], n), "warn": warn, "error": rng.random(n) < 0.03,
        "healthy": rng.random(n) < 0.9, "x_hist": rng.normal(0, 3, (n, 8)) + rng.choice([0.0, 1e-3], (n, 1)),
        "total": rng.normal(0, 10, n), "terms": rng.normal(0, 10, (4, n)), "final_x": rng.normal(0, 1, n),
        "obs": np.zeros((n, 27)), "dt": 0.05, "max_steps": 60,
    }


def _ties(st, half, k, stall_distance, w1):
    """Rows 0-4 running, finite, no warnings, each on one threshold exactly (the
    checks are strict: a tie does not end the episode), or non-finite only in the
    last state column; returns row 0's up_z, to be used as the flip threshold."""
    rows = slice(0, 5)
    st["active"][rows], st["error"][rows], st["warn"][rows] = True, False, 0
    st["steps"][rows] = k - 1  # this step is their k-th
    qv = st["qv"]
    qv[rows] = np.abs(qv[rows]) * 0.1  # finite, inside the field, not flipped (w > 0 small tilt below)
    qv[rows, 3] = 1.0
    qv[0, 3:7] = [0.8, 0.6, -0.3, 0.1]  # tilted: its up_z is the threshold
    qv[1, 0] = half[0]  # |x| == half_x
    qv[2, 1] = -half[1]  # |y| == half_y
    qv[3, 0], st["x_hist"][3, (k + 1) % w1] = 1.0, 1.0 - stall_distance  # moved exactly stall_distance
    qv[4, -1] = np.nan  # the last qvel only
    st["x_after"][rows] = qv[rows, 0]
    return float(reward.up_z(*qv[0, 3:7]))


def test_advance_is_the_numpy_bookkeeping():
    rng = np.random.default_rng(11)
    n = 400
    seen: set[str] = set()
    for trial in range(12):
        half = (2.5, 3.0)
        exact_contacts, survive_term = bool(trial % 4 < 2), bool(trial % 3 == 0)
        k = (3, 7, 8, 60)[trial % 4]  # the tie rows' step: before, at and after the stall window; the time limit
        want = _state(rng, n)
        threshold = _ties(want, half, k, stall_distance=0.5, w1=8)
        s = physics.AntSettings(stall_window=7, stall_distance=0.5, flip_threshold=(threshold, -0.3, -0.1)[trial % 3],
                                terminate_when_unhealthy=bool(trial % 2), forward_reward_weight=(1.0, 0.7)[trial % 2])
        want["reason"] = np.full(n, "", dtype=object)
        got = {key: v.copy() if isinstance(v, np.ndarray) else v for key, v in want.items()}
        got["code"] = np.zeros(n, dtype=np.int8)
        run0 = want["active"].copy()
        with np.errstate(all="ignore"):  # the NaN rows, as in the environment's numpy scalars
            ended_want = _reference_by_step(want, s, half, exact_contacts, survive_term)
        ended = kernel.advance(
            kernel.Rows(got["active"], got["steps"], got["code"], got["x_before"], got["x_hist"], got["total"],
                        got["terms"], got["final_x"], got["obs"]),
            kernel.Step(got["qv"], got["x_after"], got["ctrl_cost"], got["contact"], got["survive"], got["warn"],
                        got["error"], got["healthy"]),
            kernel.Limits(np.arange(3), np.full(n, half[0]), np.full(n, half[1])),
            kernel.Rules(got["dt"], s.forward_reward_weight, got["max_steps"], s.stall_window, s.stall_distance,
                         s.flip_threshold, True, s.terminate_when_unhealthy, True, exact_contacts, survive_term),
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
    code = ("from numba.core import caching\n"
            "caching.CacheImpl._locator_classes = []\n"  # what numba has when nothing is writable
            "from coevo.evaluation import kernel\n"
            "assert kernel.up_z(0.0, 1.0, 0.0, 0.0) == -1.0\n"
            "assert type(kernel._advance._cache).__name__ == 'NullCache'\n")  # not cached, still compiled
    subprocess.run([sys.executable, "-c", code], check=True)


def test_without_numba_the_batch_backend_says_what_to_do(tmp_path, monkeypatch):
    """coevo installed before numba was a dependency: one line naming it, exit 2; Ray's auto inner picks process."""
    fake = tmp_path / "no-numba" / "numba"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ModuleNotFoundError(\"No module named 'numba'\", name='numba')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(fake.parent), os.environ.get("PYTHONPATH")])))
    p = coevo("train", "--out", str(tmp_path / "run"), env=env, check=False)  # the default backend: batch
    assert p.returncode == 2 and "Traceback" not in p.stderr
    (line,) = p.stderr.strip().splitlines()
    assert line.startswith("error: the batch backend needs numba") and "--backend process" in line
    assert not (tmp_path / "run").exists()

    assert backends.ray_inner() == "batch-threads"
    monkeypatch.setitem(sys.modules, "numba", None)  # import numba now fails here
    assert backends.ray_inner() == "process"
