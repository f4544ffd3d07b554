"""The batched evaluator gives the reference rollout's results bit for bit."""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import numpy as np
import psutil
import pytest

from coevo.body import morphology as M
from coevo.body import physics
from coevo.body.ant_settings import AntSettings
from coevo.evaluation.batch import BatchEvaluator
from coevo.evaluation.contract import RETRIES, EpisodeResult, Job
from coevo.evaluation.pool import LocalEvaluator
from coevo.evaluation.rollout import rollout
from coevo.terrains.base import TerrainData

pytestmark = pytest.mark.slow  # worker pools, killed workers, whole runs (the quick subset: pytest -m "not slow")

STUDY = AntSettings(terminate_when_unhealthy=False, healthy_reward=0.0, contact_cost_weight=0.0)
# the study's terminations, with a short stall window so that stalls happen in short episodes
SHORT = STUDY.model_copy(update={"stall_window": 25, "flip_threshold": -0.75})
# Ant-v5's reward (contact cost, healthy reward) and unhealthy termination, range measured above ground
ANT_V5 = AntSettings(contact_cost_weight=5e-4, healthy_reward=1.0, terminate_when_unhealthy=True,
                     healthy_z_range=(0.35, 2.5), stall_window=40)
TERRAINS = ["flat", "rough:block_size=2,floor_height=0.4", "hills:scale=10,floor_height=2.4"]


def reference(job: Job):
    return rollout(job.morphology, job.weights, job.terrain, seed=job.seed, env_kwargs=job.settings, xml_file=job.xml_file,
                   max_steps=job.max_steps)


def ant_xml_variant(path: Path, old: str, new: str) -> str:
    src = Path(physics.ant_xml_path()).read_text()
    assert old in src
    path.write_text(src.replace(old, new))
    return str(path)


OPTION = '<option integrator="RK4" timestep="0.01"/>'


@pytest.fixture(scope="module")
def jobs(tmp_path_factory) -> list[Job]:
    """Jobs mixing bodies, terrains, settings and lengths, with every termination reason."""
    tmp = tmp_path_factory.mktemp("xml")
    rng = np.random.default_rng(2024)
    out: list[Job] = []
    for k in range(9):  # 3 bodies per terrain, random brains: flips, stalls, time limits
        w = rng.normal(0, (0.5, 0.02, 0.2)[k // 3], 728)
        out.append(Job(M.DEFAULT_BOUNDS.sample(rng), w, TERRAINS[k % 3], int(rng.integers(2**31)), SHORT, 120))
    for k in range(3):  # contact cost computed exactly, healthy reward, unhealthy terminations
        w = rng.normal(0, 0.3, 728)
        out.append(Job(M.DEFAULT_BOUNDS.sample(rng), w, TERRAINS[k], k, ANT_V5, 60))
    out.append(Job(M.DEFAULT_MORPHOLOGY, rng.normal(0, 0.3, 728), "flat", 5, AntSettings(), 40))  # Ant-v5 itself
    # a field 1.2 m wide: the torso leaves it ("edge")
    tiny = TerrainData(name="test:tiny", kind="rough", heights=rng.uniform(0, 0.1, (9, 9)), size_x=0.6, size_y=0.6)
    for k in range(2):
        out.append(Job(M.DEFAULT_BOUNDS.sample(rng), rng.normal(0, 0.5, 728), tiny, k, STUDY, 80))
    # blow-ups: NaN actions (a bad-ctrl warning at once), and a 200x gear (unstable within ~20 steps)
    out.append(Job(M.DEFAULT_BOUNDS.sample(rng), np.full(728, np.nan), "flat", 1, STUDY, 50))
    gear = ant_xml_variant(tmp / "gear.xml", 'gear="150"', 'gear="30000"')
    for k in range(3):
        out.append(Job(M.DEFAULT_BOUNDS.sample(rng), rng.normal(0, 0.5, 728), TERRAINS[k], k, STUDY, 60, gear))
    # MuJoCo errors in some simulations of a call: an arena that overflows once enough contacts form
    bodies = [(M.DEFAULT_BOUNDS.sample(rng), rng.normal(0, 0.5, 728)) for _ in range(4)]
    out.extend(small_arena_jobs(tmp, bodies))
    return out


def arena_jobs(xml: str, bodies, terrain: str = "flat", max_steps: int = 60) -> list[Job]:
    return [Job(m, w, terrain, k, STUDY, max_steps, xml) for k, (m, w) in enumerate(bodies)]


ARENA_SIZES = range(2048, 65536, 512)
"""Arena sizes (bytes) tried for ``<size memory=...>``. How much arena a step needs
changes between MuJoCo releases (4.1.0 needs less than 4.0), so the tests look for the
size that does what they need instead of fixing one."""


def small_arena_jobs(tmp: Path, bodies) -> list[Job]:
    """Jobs on the smallest arena where every body compiles and some, not all, of the
    episodes end in a MuJoCo error mid-episode (or, failing that, all do at different steps)."""
    fallback = None
    for size in ARENA_SIZES:
        xml = ant_xml_variant(tmp / f"small-{size}.xml", OPTION, OPTION + f'<size memory="{size}"/>')
        jobs = arena_jobs(xml, bodies)
        try:
            refs = [reference(j) for j in jobs]
        except ValueError:  # MuJoCo cannot compile the model in this arena yet
            continue
        erred = [r for r in refs if r.reason == "non_finite" and r.steps > 1]
        if 0 < len(erred) < len(refs):
            return jobs
        if fallback is None and len({r.steps for r in erred}) > 1:
            fallback = jobs
    assert fallback is not None, "no arena size makes MuJoCo err mid-episode"
    return fallback


@pytest.fixture(scope="module")
def references(jobs) -> list:
    return [reference(j) for j in jobs]


@pytest.fixture(autouse=True)
def _mujoco_log_in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to ./MUJOCO_LOG.TXT


def assert_identical(got, want):
    assert len(got) == len(want)
    for k, (g, w) in enumerate(zip(got, want)):
        assert g.total_return == w.total_return, k
        assert g.steps == w.steps, k
        assert g.reason == w.reason, k
        assert g.reward_terms == w.reward_terms, k
        assert g.final_x == w.final_x, k
        assert g == w, k


@pytest.mark.parametrize("threads", [1, 2])
def test_bit_identical_to_rollout(jobs, references, threads, monkeypatch):
    from coevo.evaluation import batch

    raised = []  # simulations MuJoCo raised in (a SimulationError for some of a call's simulations)
    step = batch._step

    def counting_step(b, ids, nstep):
        error = step(b, ids, nstep)
        raised.extend(ids[error])
        return error

    monkeypatch.setattr(batch, "_step", counting_step)
    ev = BatchEvaluator(threads)
    try:
        got = ev.map(jobs)
    finally:
        ev.close()
    assert ev.fallbacks == 0  # every job ran batched, none on the reference path
    assert_identical(got, references)
    assert raised  # the error path ran


def test_the_jobs_exercise_every_ending(jobs, references):
    """A guard on the fixture: without these endings the identity test proves less."""
    reasons = [r.reason for r in references]
    for reason in ("time_limit", "stalled", "flipped", "edge", "unhealthy", "non_finite"):
        assert reason in reasons, reason
    kinds = {j.terrain.split(":")[0] for j in jobs if isinstance(j.terrain, str)}
    assert kinds == {"flat", "rough", "hills"}
    # early endings at different steps within one batch: the ended ones stop being stepped
    assert len({r.steps for r in references}) > 8
    contact = [r for j, r in zip(jobs, references) if j.settings.contact_cost_weight != 0]
    assert any(r.reward_terms["reward_contact"] < 0 for r in contact)
    assert any(r.reward_terms["reward_survive"] > 0 for r in contact)
    # MuJoCo errors end only the simulations that raised: of the small-arena jobs, some erred, at different steps
    small = [r for j, r in zip(jobs, references) if "small-" in j.xml_file]
    erred = [r for r in small if r.reason == "non_finite"]
    assert erred
    assert len(erred) < len(small) or len({r.steps for r in erred}) > 1
    gear = [r for j, r in zip(jobs, references) if "gear.xml" in j.xml_file]
    assert any(r.reason == "non_finite" and r.steps > 1 for r in gear)  # instability warnings mid-episode
    nan = [r for j, r in zip(jobs, references) if np.isnan(j.weights).any()]
    assert nan[0].reason == "non_finite" and nan[0].steps == 1 and nan[0].total_return == 0.0


def test_thread_counts_and_repeats_agree(jobs):
    subset = jobs[:12]
    with BatchEvaluator(1, cache_size=0) as a, BatchEvaluator(2, cache_size=4, max_batch=5) as b:
        ra = a.map(subset)
        rb = b.map(subset)  # groups split into batches of at most 5
        assert len(b.cache) == 4  # bounded
        rb2 = b.map(subset[::-1])[::-1]  # other order, some models from the cache
        assert b.cache.hits > 0
    assert ra == rb == rb2


def test_errors_and_unsupported_settings_take_the_reference_path(tmp_path):
    rng = np.random.default_rng(0)
    w = rng.normal(0, 0.2, 728)
    body = M.DEFAULT_BOUNDS.sample(rng)
    # an observation that is not the controller's 27 numbers: run by rollout, which raises
    job = Job(body, w, "flat", 3, STUDY.model_copy(update={"exclude_current_positions_from_observation": False}), 30)
    with BatchEvaluator(2) as ev:
        with pytest.raises(ValueError):
            ev.map([job])
        assert ev.fallbacks == 1
    # the reference's own errors: 105 observations for a 27-input brain, a bad body, a failing reset
    bad = [Job(body, w, "flat", 0, AntSettings(include_cfrc_ext_in_observation=True), 10),
           Job(np.full(16, -1.0), w, "flat", 0, STUDY, 10)]
    for job in bad:
        with pytest.raises(ValueError):
            reference(job)
        with BatchEvaluator(1) as ev, pytest.raises(ValueError):
            ev.map([job])


def outcome(fn):
    """What a call gives: its result, or the type of the error it raised."""
    try:
        return fn()
    except Exception as exc:  # noqa: BLE001 - the type is the outcome compared
        return type(exc)


def test_arena_sizes_across_every_failure_agree_with_the_reference(tmp_path):
    """Across arena sizes from too small to compile, through failing to reset or to
    step, to enough: the batch gives what the reference path gives (``run_job``: the
    rollout, a body MuJoCo cannot compile scoring -inf), or raises what it raises.
    A batch simulation MuJoCo refuses to reset runs on the reference path."""
    from coevo.evaluation.contract import INVALID_MODEL
    from coevo.evaluation.pool import run_job

    rng = np.random.default_rng(0)
    bodies = [(M.DEFAULT_BOUNDS.sample(rng), rng.normal(0, 0.2, 728))]
    seen = set()
    with BatchEvaluator(1) as ev:
        for size in (int(2048 * 1.25**k) for k in range(40)):  # 2 KB to 12 MB
            xml = ant_xml_variant(tmp_path / f"arena-{size}.xml", OPTION, OPTION + f'<size memory="{size}"/>')
            (job,) = arena_jobs(xml, bodies, "rough:block_size=2,floor_height=0.4", 20)
            want = outcome(lambda: run_job(job))
            before = ev.fallbacks
            got = outcome(lambda: ev.map([job]))
            assert got == ([want] if isinstance(want, EpisodeResult) else want), size
            if not isinstance(want, EpisodeResult):  # the reference raised: MuJoCo refused the reset
                assert ev.fallbacks == before + 1, size
                seen.add("reset")
            else:
                seen.add({INVALID_MODEL: "compile", "non_finite": "step"}.get(want.reason, "runs"))
            if "runs" in seen:
                break
    # between too small to compile and enough, MuJoCo failed a reset (4.0) or a step (4.1)
    assert {"compile", "runs"} <= seen and seen & {"reset", "step"}, seen


def test_empty_map_and_close():
    ev = BatchEvaluator()
    assert ev.threads >= 1
    assert ev.map([]) == []
    ev.close()
    ev.close()
    with pytest.raises(ValueError):
        BatchEvaluator(-1)


TINY = {
    "seed": 5,
    "budget": {"generations": 3},
    "optimizer": {"kind": "xnes", "sigma0": 0.05, "popsize": 6},
    "env": {"episode_steps": 30, "stall_window": 10},
    "training": {"suite": "train", "terrains": ["flat", "rough:block_size=2,floor_height=0.3"], "validate_from": 0},
}


def run_trainer(run_dir: Path, evaluator, base: dict = TINY) -> tuple[list[dict], dict, dict]:
    from coevo.config import load_config
    from coevo.run.trainer import Trainer

    trainer = Trainer(load_config(base=base), run_dir, evaluator=evaluator)
    trainer.start()
    trainer.run()
    recs = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    for r in recs:
        r.pop("wall_s", None)
    doc = json.loads((run_dir / "archive.json").read_text())
    with np.load(run_dir / "archive.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return recs, doc, arrays


# the learning options: observation statistics summed by each backend, SNES, k environments
LEARNING = {**TINY, "optimizer": {"kind": "snes", "sigma0": 0.05, "popsize": 6, "mirrored": True},
            "obs_norm": {"enabled": True}, "training": {**TINY["training"], "envs_per_generation": 2}}


@pytest.mark.parametrize("base", [TINY, LEARNING], ids=["study", "learning-options"])
@pytest.mark.parametrize("backend", ["batch", "batch-threads"])
def test_trainer_with_the_batch_evaluator_matches_the_local_one(tmp_path, backend, base):
    from coevo.evaluation.backends import make_evaluator

    local = run_trainer(tmp_path / "local", LocalEvaluator(1), base)
    with make_evaluator(backend, 2) as ev:
        batched = run_trainer(tmp_path / "batch", ev, base)
    assert len(local[0]) == 3 and local[0][-1]["env_steps"] > 0
    assert local[0] == batched[0]
    assert local[1] == batched[1] and local[1]["entries"]
    assert local[2].keys() == batched[2].keys()
    for k in local[2]:
        assert np.array_equal(local[2][k], batched[2][k]), k


class AskEvery:
    """A ``batch.Handoff`` that asks for episodes at every ``period``-th control step and keeps what it gets."""

    def __init__(self, period: int) -> None:
        self.period, self.polls, self.given = period, 0, []

    def asked(self) -> bool:
        self.polls += 1
        return self.polls % self.period == 0

    def give(self, episodes) -> None:
        self.given.append(episodes)


def test_episodes_handed_over_mid_episode_end_as_where_they_started(jobs, references):
    """Episodes given away between control steps (again and again) and continued by
    other evaluators give the references bit for bit, whatever their ending."""
    from coevo.evaluation.batch import MIN_LEFT, MOVED

    first = AskEvery(7)
    got = BatchEvaluator(1).map(jobs, handoff=first)
    moved_twice = 0

    def continue_elsewhere(given, owner):  # given: [(tag, state)], owner: tag -> job index
        nonlocal moved_twice
        again = AskEvery(5)
        out = BatchEvaluator(1).resume([(jobs[owner(t)], st) for t, st in given], handoff=again)
        for (t, _), r in zip(given, out):
            if r == MOVED:
                moved_twice += 1
            else:
                got[owner(t)] = r
        for more in again.given:
            if more:
                continue_elsewhere(more, lambda t2, given=given: owner(given[t2][0]))

    moved = [t for batch in first.given for t, _ in batch]
    assert all(got[t] == MOVED for t in moved)
    for batch in first.given:
        if batch:
            continue_elsewhere(batch, lambda t: t)
    assert_identical(got, references)
    assert len(moved) >= 8 and moved_twice >= 2
    reasons = {references[t].reason for t in moved}
    assert {"stalled", "time_limit"} <= reasons and len(reasons) >= 3, reasons
    assert all(jobs[t].settings.contact_cost_weight == 0 for t in moved)  # a persistent batch keeps its own
    assert all(jobs[t].max_steps >= MIN_LEFT for t in moved)


# ---------------------------------------------------------------- BatchPool: the batch backend's processes


STEADY = STUDY.model_copy(update={"stall_window": None, "flip_threshold": None})
"""The study's reward without its terminations: every episode runs to its step limit."""


def _random_job(rng, terrain, seed, settings, steps):
    """A random body and brain (drawn in that order from ``rng``)."""
    return Job(M.DEFAULT_BOUNDS.sample(rng), rng.normal(0, 0.1, 728), terrain, seed, settings, steps)


@pytest.fixture(scope="module")
def uneven(jobs, references):
    """Short episodes for worker 0 (even places), 600-step ones for worker 1: worker 0
    runs out of work long before worker 1 and takes episodes from it."""
    rng = np.random.default_rng(7)
    long = [_random_job(rng, TERRAINS[k % 2], k, STEADY, 600) for k in range(6)]
    out = [j for pair in zip(jobs[:6], long) for j in pair]
    want = [r for pair in zip(references[:6], [reference(j) for j in long]) for r in pair]
    return out, want


def test_a_worker_out_of_work_takes_running_episodes(uneven):
    from coevo.evaluation.batch_pool import BatchPool

    jobs, want = uneven
    with BatchPool(2) as pool, BatchPool(2, steal=False) as alone:
        assert_identical(pool.map(jobs), want)
        assert pool.moved >= 3  # half of worker 1's six at least once
        assert_identical(alone.map(jobs), want)
        assert alone.moved == 0


def test_a_busy_worker_that_cannot_give_yet_gives_from_a_later_batch(monkeypatch):
    """Worker 1's share runs a batch that cannot give episodes (exact contact cost: a
    persistent batch) when worker 0 asks, then a batch of long episodes: the request
    waits, and episodes of the second batch move."""
    from coevo.evaluation import batch_pool

    rng = np.random.default_rng(8)
    short = [_random_job(rng, "flat", k, STEADY, 10) for k in range(6)]
    contacts = [_random_job(rng, "flat", k, STEADY.model_copy(update={"contact_cost_weight": 5e-4}), 300) for k in range(2)]
    long = [_random_job(rng, "flat", k, STEADY, 400) for k in range(4)]
    jobs = [j for pair in zip(short, contacts + long) for j in pair]
    want = [reference(j) for j in jobs]
    moved: list[int] = []
    record = batch_pool._Map._moved

    def recording(self, v, episodes):
        moved.extend(self.task[v][tag] for tag, _ in episodes)
        return record(self, v, episodes)

    monkeypatch.setattr(batch_pool._Map, "_moved", recording)
    with batch_pool.BatchPool(2) as pool:
        assert_identical(pool.map(jobs[:2]), want[:2])  # workers warm: worker 0 asks within its 10 steps
        moved.clear()
        assert_identical(pool.map(jobs), want)
    assert moved and all(jobs[i].max_steps == 400 for i in moved)


@pytest.mark.parametrize("kill_on", ["resume", "steal"])
def test_a_worker_killed_around_a_handover_costs_nothing(uneven, monkeypatch, kill_on):
    """The worker continuing given-away episodes, or the one asked to give them, is
    SIGKILLed: their unfinished jobs run again from their start on a new worker."""
    from coevo.evaluation import batch_pool, batch_worker

    jobs, want = uneven
    send = batch_worker.Worker.send
    killed = []

    def send_then_kill(worker, msg):
        ok = send(worker, msg)
        if msg is not None and msg[0] == kill_on and not killed:
            killed.append(worker.proc.pid)
            os.kill(worker.proc.pid, signal.SIGKILL)
        return ok

    monkeypatch.setattr(batch_worker.Worker, "send", send_then_kill)
    with batch_pool.BatchPool(2) as pool:
        assert_identical(pool.map(jobs), want)
        assert killed and killed[0] not in pool.pids() and len(pool.pids()) == 2


@pytest.mark.parametrize("processes", [2, 3])
def test_the_pool_gives_the_references_whatever_its_size(jobs, references, processes):
    from coevo.evaluation.batch_pool import BatchPool

    with BatchPool(processes) as pool:
        assert_identical(pool.map(jobs), references)
        assert len(pool.pids()) == processes and os.getpid() not in pool.pids()
        assert pool.map(jobs[:1]) == references[:1]  # fewer jobs than workers
        assert pool.map([]) == []
        pids = pool.pids()
    assert not any(psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE for p in pids)


def test_a_killed_pool_worker_is_replaced_and_its_share_run_again(jobs, references, monkeypatch):
    from coevo.evaluation import batch_pool, batch_worker

    sends = []
    send = batch_worker.Worker.send

    def send_then_kill(worker, msg):
        ok = send(worker, msg)
        if msg is not None and msg[0] == "map":
            sends.append(worker.proc.pid)
            if len(sends) in kill_at:  # SIGKILL while it simulates its share (as the OOM killer does)
                os.kill(worker.proc.pid, signal.SIGKILL)
        return ok

    monkeypatch.setattr(batch_worker.Worker, "send", send_then_kill)
    kill_at = {1}
    with batch_pool.BatchPool(2) as pool:
        assert_identical(pool.map(jobs), references)
        assert len(sends) == 3 and sends[2] not in sends[:2]  # the killed worker's share ran on a new one
        assert sends[0] not in pool.pids() and len(pool.pids()) == 2
        kill_at = {4, 6, 7}  # the same share kills its worker RETRIES + 1 times: the run is told, with the exit code
        with pytest.raises(RuntimeError, match=f"died {RETRIES + 1} times on the same jobs .*exit code -9"):
            pool.map(jobs)
        kill_at = set()
        assert pool.map(jobs[:4]) == references[:4]  # and the pool still works


def test_an_interrupted_map_leaves_no_stale_replies(jobs, references, monkeypatch):
    """Ctrl-C while the workers simulate: the next map gets its own results, not the interrupted one's."""
    from coevo.evaluation import batch_pool, batch_worker

    recv = batch_worker.Worker.recv
    interrupt = [True]

    def interrupted_recv(worker):
        if interrupt[0]:
            interrupt[0] = False
            raise KeyboardInterrupt
        return recv(worker)

    with batch_pool.BatchPool(2) as pool:
        assert pool.map(jobs[:4]) == references[:4]
        monkeypatch.setattr(batch_worker.Worker, "recv", interrupted_recv)
        with pytest.raises(KeyboardInterrupt):
            pool.map(jobs[4:8])
        assert pool.map(jobs[8:12]) == references[8:12]
        assert pool.map(jobs[:3]) == references[:3]


def test_one_process_without_numba_is_one_line_too(monkeypatch):
    from coevo.evaluation.backends import BackendUnavailable, make_evaluator

    for name in [m for m in sys.modules if m == "numba" or m.startswith(("numba.", "coevo.evaluation.batch", "coevo.evaluation.kernel"))]:
        monkeypatch.delitem(sys.modules, name)
    import coevo.evaluation

    for attr in ("batch", "batch_pool", "kernel"):  # `from coevo.evaluation import batch` would find these
        monkeypatch.delattr(coevo.evaluation, attr, raising=False)
    monkeypatch.setitem(sys.modules, "numba", None)  # import numba fails in this process
    with pytest.raises(BackendUnavailable, match="the batch backend needs numba"):
        make_evaluator("batch", 1)  # one process: the batch path runs here, no workers


def test_the_pool_raises_the_episode_codes_own_errors():
    from coevo.evaluation.batch_pool import BatchPool

    rng = np.random.default_rng(0)
    bad = Job(np.full(16, -1.0), rng.normal(0, 0.2, 728), "flat", 0, STUDY, 10)
    good = Job(M.DEFAULT_MORPHOLOGY, rng.normal(0, 0.2, 728), "flat", 0, STUDY, 10)
    with pytest.raises(ValueError) as want:
        reference(bad)
    with BatchPool(2) as pool:
        with pytest.raises(ValueError) as got:
            pool.map([good, bad])
        assert str(got.value) == str(want.value)
        assert any("in an evaluation worker" in note for note in got.value.__notes__)
        assert pool.map([good]) == [reference(good)]
    with pytest.raises(ValueError, match="processes must be >= 0"):
        BatchPool(-1)


def test_pool_workers_end_with_a_killed_caller(tmp_path):
    """SIGKILL of the caller (a killed ``coevo train``) leaves no worker running."""
    import subprocess
    import sys
    import time

    script = tmp_path / "caller.py"
    script.write_text(
        "import sys, time\n"
        "from coevo.evaluation.batch_pool import BatchPool\n"
        "from coevo.evaluation.contract import Job\n"
        "from coevo.body.morphology import DEFAULT_MORPHOLOGY\n"
        "import numpy as np\n"
        "if __name__ == '__main__':\n"
        "    pool = BatchPool(2)\n"
        "    jobs = [Job(np.array(DEFAULT_MORPHOLOGY), np.zeros(728), 'flat', k, max_steps=5) for k in range(2)]\n"
        "    pool.map(jobs)\n"
        "    print(*pool.pids(), flush=True)\n"
        "    long = [Job(j.morphology, j.weights, j.terrain, j.seed, max_steps=200) for j in jobs * 400]\n"
        "    pool.map(long)  # ~15 s: killed while the workers simulate\n"
    )
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    pids = [int(p) for p in proc.stdout.readline().split()]
    assert len(pids) == 2
    time.sleep(0.5)
    assert all(psutil.pid_exists(p) for p in pids)
    proc.kill()
    proc.wait()
    deadline = time.time() + 60
    while time.time() < deadline:
        alive = [p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
        if not alive:
            break
        time.sleep(0.1)
    assert not alive


def test_a_script_without_a_main_guard_is_told(tmp_path):
    import subprocess

    script = tmp_path / "unguarded.py"
    script.write_text(
        "import numpy as np\n"
        "from coevo.evaluation.batch_pool import BatchPool\n"
        "from coevo.evaluation.contract import Job\n"
        "from coevo.body.morphology import DEFAULT_MORPHOLOGY\n"
        "BatchPool(2).map([Job(np.array(DEFAULT_MORPHOLOGY), np.zeros(728), 'flat', k, max_steps=5) for k in range(2)])\n"
    )
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert p.returncode != 0
    assert "died while starting" in p.stderr and "if __name__ == '__main__':" in p.stderr
