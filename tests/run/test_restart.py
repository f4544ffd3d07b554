"""Restarts (``coevo.run.restart``): when they happen, the new search's λ, mean, σ and
seeds, the generalist kept across them, resume across one bit for bit, and the
config's refusals."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from coevo.config import ConfigError, load_config
from coevo.run.archive import Archive, ArchiveEntry
from coevo.run.restart import RestartConfig, due, grown
from coevo.run.seeding import INIT, OPTIMIZER, child_seed, search_key
from coevo.run.trainer import Trainer
from coevo.strategies import OPTIMIZERS, CMAESConfig, SNESConfig, XNESConfig, from_config, from_state
from tests.clihelpers import assert_same_run, coevo

OPTIMIZER_OF = {  # each member small: λ as it starts
    "xnes": {"kind": "xnes", "sigma0": 0.05, "popsize": 5},
    "snes": {"kind": "snes", "sigma0": 0.05, "popsize": 4, "mirrored": True},
    "cmaes": {"kind": "cmaes", "sigma0": 0.05, "popsize": 5},
}
BASE = {
    "seed": 4,
    "budget": {"generations": 8},
    "optimizer": OPTIMIZER_OF["snes"],
    "env": {"episode_steps": 20, "stall_window": 10},
    "training": {"terrains": ["flat"], "validate_from": 0, "validation_steps": 20,
                 "restart": {"enabled": True, "patience": 1}},
}


def config(*overrides: str, optimizer: str = "snes", base=BASE):
    return load_config(base=dict(base, optimizer=OPTIMIZER_OF[optimizer]), overrides=list(overrides))


def records(run: Path) -> list[dict]:
    return [json.loads(l) for l in (run / "metrics.jsonl").read_text().splitlines()]


class Watch:
    """``on_generation``: after each generation, the archive's entries and, when the
    search was restarted after it, the new optimizer as it starts (a copy)."""

    def __init__(self) -> None:
        self.entries: list[list[ArchiveEntry]] = []
        self.restarted: dict[int, tuple] = {}  # generation -> (optimizer copy, state restarts)
        self._restarts = 0

    def __call__(self, tr: Trainer, record: dict) -> None:
        self.entries.append(copy.deepcopy(tr.archive.entries))
        if tr.state.restarts != self._restarts:
            self._restarts = tr.state.restarts
            self.restarted[record["generation"]] = (from_state(tr.optimizer.state_dict()), tr.state.restarts)


def train(run: Path, cfg, watch: Watch | None = None) -> Trainer:
    tr = Trainer(cfg, run, workers=1)
    tr.start()
    tr.run(watch)
    return tr


# ------------------------------------------------------------------ the rules


def test_lambda_grows_by_the_factor_rounded_to_what_the_optimizer_takes():
    assert grown(XNESConfig(popsize=5), 5, 2.0).popsize == 10
    assert grown(XNESConfig(popsize=5), 5, 1.3).popsize == 7  # 6.5, rounded half up
    assert grown(XNESConfig(popsize=7), 7, 1.0).popsize == 7  # factor 1: plain restarts
    mirrored = SNESConfig(popsize=4, mirrored=True)
    assert grown(mirrored, 4, 1.5).popsize == 6
    assert grown(mirrored, 6, 1.5).popsize == 10  # 9 is odd: mirrored pairs need 10
    assert grown(SNESConfig(popsize=6), 6, 1.5).popsize == 9  # without mirrored, 9 stands
    assert grown(XNESConfig(popsize=6000), 6000, 2.0).popsize == 10_000  # capped at the config's bound
    assert grown(CMAESConfig(popsize=9999), 9999, 3.0).popsize == 10_000
    odd_cap = grown(SNESConfig(popsize=9998, mirrored=True), 9998, 1.00015)  # 9999.5 -> 10 000, even
    assert odd_cap.popsize == 10_000
    before = CMAESConfig(sigma0=0.3, popsize=5, options={"CMA_diagonal": True})
    after = grown(before, 5, 2.0)
    assert type(after) is CMAESConfig and after.model_dump() == {**before.model_dump(), "popsize": 10}


def entry(score: float) -> ArchiveEntry:
    return ArchiveEntry(index=-1, phase=0, generation=0, score=score, scores={"flat": score},
                        morphology=np.zeros(16), weights=np.zeros(728), genome=np.zeros(744))


def test_due_after_patience_generations_without_an_append_and_a_generalist_to_keep():
    on = RestartConfig(enabled=True, patience=2, max_restarts=2)
    a = Archive()
    a.offer(None), a.offer(None)
    assert not due(a, 0, 0, on)  # no generalist yet: nothing to keep or start from
    a.offer(entry(1.0))
    a.offer(None)
    assert not due(a, 0, 0, on)  # 1 generation of patience 2
    a.offer(None)
    assert due(a, 0, 0, on) and due(a, 0, 1, on)
    assert not due(a, 0, 2, on)  # max_restarts reached
    assert not due(a, 0, 0, on.model_copy(update={"enabled": False}))
    a.offer(entry(2.0))
    assert not due(a, 0, 0, on)  # an append resets the count


def test_refusals_are_one_line_naming_the_field():
    both = pytest.raises(ConfigError, config, "training.partition.enabled=true")
    assert "\n" not in str(both.value)
    assert "restart.enabled" in str(both.value) and "partition.enabled" in str(both.value)
    for override, field in (("training.restart.patience=0", "training.restart.patience"),
                            ("training.restart.popsize_factor=0.5", "training.restart.popsize_factor"),
                            ("training.restart.start=centre", "training.restart.start"),
                            ("training.restart.max_restarts=0", "training.restart.max_restarts"),
                            ("training.restart.sigma0=1", "training.restart.sigma0")):
        err = pytest.raises(ConfigError, config, override)
        assert str(err.value).startswith(field + ":") and "\n" not in str(err.value), override
    assert config("training.partition.enabled=true", "training.restart.enabled=false").training.partition.enabled


def test_the_command_refuses_restarts_with_partitioning_in_one_line(tmp_path: Path):
    p = coevo("train", "--set", "training.restart.enabled=true", "--set", "training.partition.enabled=true",
              "--out", str(tmp_path / "run"), check=False)
    assert p.returncode != 0 and "Traceback" not in p.stderr + p.stdout
    lines = [l for l in p.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and "restart.enabled" in lines[0] and "partition.enabled" in lines[0], p.stderr
    assert not (tmp_path / "run" / "checkpoint.npz").exists()


# ------------------------------------------------------------------ runs


def expected_restarts(recs: list[dict], patience: int, max_restarts: int) -> list[int]:
    """The restart count each generation should run with: the archive's counter
    (reset by an append or a restart) replayed from the records."""
    since, restarts, out = 0, 0, []
    for r in recs:
        out.append(restarts)
        since = 0 if r["archive_added"] else since + 1
        if since >= patience and restarts < max_restarts and r["archive_size"]:
            restarts, since = restarts + 1, 0
    return out


@pytest.mark.parametrize("optimizer", OPTIMIZERS.names())
def test_a_restart_happens_when_g_stops_improving_and_lambda_grows(tmp_path: Path, optimizer: str):
    watch = Watch()
    tr = train(tmp_path, config(optimizer=optimizer), watch)
    recs = records(tmp_path)
    got = [r["restarts"] for r in recs]
    assert got == expected_restarts(recs, 1, 9)
    assert got[-1] >= 1 or tr.state.restarts >= 1, "patience 1 over 8 generations must restart"
    lam0 = OPTIMIZER_OF[optimizer]["popsize"]
    assert [r["popsize"] for r in recs] == [lam0 * 2 ** k for k in got]
    assert all(r["popsize"] % 2 == 0 for r in recs) or optimizer != "snes"  # mirrored pairs
    for gen, (opt, k) in watch.restarted.items():
        # the new search as it starts: λ, σ0, its mean at the generalist's genome, its seed
        assert opt.popsize == lam0 * 2 ** k and opt.sigma == OPTIMIZER_OF[optimizer]["sigma0"]
        assert np.array_equal(opt.mean, watch.entries[gen][-1].genome)
        cfg = grown(tr.config.optimizer, lam0 * 2 ** (k - 1), 2.0)
        fresh = from_config(cfg, watch.entries[gen][-1].genome, seed=child_seed(tr.algorithm.root, OPTIMIZER, 0, k))
        assert np.array_equal(fresh.ask(), opt.ask())


def same(a: ArchiveEntry, b: ArchiveEntry) -> bool:
    return (a.index, a.generation, a.score, a.scores) == (b.index, b.generation, b.score, b.scores) and all(
        np.array_equal(getattr(a, k), getattr(b, k)) for k in ("genome", "weights", "morphology"))


def test_the_generalist_survives_every_restart(tmp_path: Path):
    watch = Watch()
    tr = train(tmp_path, config("budget.generations=10"), watch)
    assert watch.restarted, "patience 1 over 10 generations must restart"
    final = tr.archive.entries
    for gen in watch.restarted:
        kept = watch.entries[gen]
        assert [same(a, b) for a, b in zip(final, kept)] == [True] * len(kept)  # nothing lost or changed
        assert all(e.score > kept[-1].score for e in final[len(kept):])  # a later entry had to beat it
    assert tr.archive.select("last") is final[-1] and final[-1].score == max(e.score for e in final)


def test_a_random_start_draws_fresh_initial_genes(tmp_path: Path):
    watch = Watch()
    tr = train(tmp_path, config("training.restart.start=random"), watch)
    assert watch.restarted
    g = tr.config.genome
    first = np.random.default_rng(child_seed(tr.algorithm.root, INIT, 0)).uniform(g.init_low, g.init_high, tr.n_genes)
    for gen, (opt, k) in watch.restarted.items():
        x0 = np.random.default_rng(child_seed(tr.algorithm.root, INIT, *search_key(0, k)))
        assert np.array_equal(opt.mean, x0.uniform(g.init_low, g.init_high, tr.n_genes))
        assert not np.array_equal(opt.mean, first) and not np.array_equal(opt.mean, watch.entries[gen][-1].genome)


def test_no_restart_before_patience_nor_past_max_restarts(tmp_path: Path):
    patient = records(train(tmp_path / "p", config("training.restart.patience=50")).run_dir)
    assert {r["restarts"] for r in patient} == {0} and {r["popsize"] for r in patient} == {4}
    capped = train(tmp_path / "m", config("budget.generations=10", "training.restart.max_restarts=1"))
    recs = records(capped.run_dir)
    assert capped.state.restarts == 1 and {r["popsize"] for r in recs} == {4, 8}
    assert [r["restarts"] for r in recs] == expected_restarts(recs, 1, 1)
    off = records(train(tmp_path / "off", config("training.restart.enabled=false")).run_dir)
    assert not {"restarts", "popsize"} & set(off[0])  # runs without restarts record what they did before


# ------------------------------------------------------------------ resume


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> tuple[Path, list[dict]]:
    run = tmp_path_factory.mktemp("restart") / "full"
    train(run, config("budget.generations=9"))
    recs = records(run)
    assert recs[-1]["restarts"] >= 1 and recs[1]["restarts"] == 0, "the restarts must fall inside the run"
    return run, recs


def test_a_run_stopped_at_any_generation_resumes_across_its_restarts_bit_for_bit(uninterrupted, tmp_path: Path):
    full, recs = uninterrupted
    at_restart = [r["generation"] for a, r in zip(recs, recs[1:]) if r["restarts"] != a["restarts"]]
    first = at_restart[0]  # restarted at the end of generation first - 1
    for stop in sorted({1, first - 1, first, first + 1} - {0}):  # before, at and just after a restart
        run = tmp_path / f"stop{stop}"
        train(run, config(f"budget.generations={stop}"))
        tr = Trainer.resume(run, workers=1, overrides=["budget.generations=9"])
        tr.run()
        assert_same_run(run, full)


def test_a_checkpoint_of_a_version_without_restarts_still_resumes(tmp_path: Path):
    off = ["training.restart.enabled=false", "budget.generations=5"]
    full = tmp_path / "full"
    train(full, config(*off))
    run = tmp_path / "old"
    train(run, config(*off[:1], "budget.generations=3"))
    with np.load(run / "checkpoint.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    doc = json.loads(str(arrays["state_json"]))
    del doc["trainer"]["restarts"], doc["config"]["training"]["restart"]  # as an older coevo wrote it
    arrays["state_json"] = np.array(json.dumps(doc))
    from coevo.run.archive import npz_bytes

    (run / "checkpoint.npz").write_bytes(npz_bytes(arrays))
    import yaml

    saved = yaml.safe_load((run / "config.yaml").read_text())
    del saved["training"]["restart"]
    (run / "config.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    tr = Trainer.resume(run, workers=1, overrides=["budget.generations=5"])
    assert tr.state.restarts == 0
    tr.run()
    assert_same_run(run, full)


@pytest.mark.slow  # a real process killed and resumed
def test_sigkill_then_resume_across_a_restart_equals_uninterrupted(uninterrupted, tmp_path: Path):
    import os
    import signal
    import subprocess
    import time

    from tests.clihelpers import entry_point

    full, recs = uninterrupted
    cfg = tmp_path / "run.yaml"
    import yaml

    cfg.write_text(yaml.safe_dump(config("budget.generations=9", "checkpoint_every=3").model_dump(mode="json")))
    run = tmp_path / "killed"
    proc = subprocess.Popen([*entry_point(), "train", "--config", str(cfg), "--out", str(run), "--workers", "1", "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    m, deadline = run / "metrics.jsonl", time.time() + 240
    while time.time() < deadline and proc.poll() is None:  # killed past a checkpoint and a restart
        if m.is_file() and (run / "checkpoint.npz").is_file() and any(
                json.loads(l).get("restarts") for l in m.read_text().splitlines()[:-1]):
            break
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert len(m.read_text().splitlines()) < len(recs), "the run finished before the kill: make it longer"
    coevo("train", "--resume", str(run), "--workers", "1", "-q")
    assert_same_run(run, full)


NO_POPSIZE = '''
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from coevo.strategies import OPTIMIZERS
from coevo.strategies.snes import SNES


class FixedConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["fixedlam"] = "fixedlam"
    sigma0: float = Field(0.05, gt=0)


class Fixed(SNES):
    kind = "fixedlam"
    Config = FixedConfig


OPTIMIZERS.register("fixedlam", Fixed, "a plugin optimizer whose lambda is not configurable")
'''


def test_restarts_are_refused_before_any_worker_for_an_optimizer_without_popsize(tmp_path: Path):
    """The check is the run config's: ``load_config``, ``coevo.train`` and the command
    all refuse it in one line naming the field, before a run directory exists."""
    import os
    import subprocess
    import sys

    (tmp_path / "noplugin.py").write_text(NO_POPSIZE)
    script = ("import noplugin, sys\n"
              "from coevo.config import ConfigError, load_config\n"
              "try:\n"
              "    load_config(overrides=['optimizer.kind=fixedlam', 'training.restart.enabled=true'])\n"
              "except ConfigError as e:\n"
              "    print(e); sys.exit(3)\n"
              "print(load_config(overrides=['optimizer.kind=fixedlam']).optimizer.kind)\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    p = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert p.returncode == 3, p.stderr
    assert p.stdout.strip().splitlines() == [
        "training.restart.enabled: optimizer 'fixedlam' has no popsize to grow; "
        "turn restarts off or use an optimizer with one"]
    p = subprocess.run([sys.executable, "-c", script.replace(", 'training.restart.enabled=true'", "")],
                       cwd=tmp_path, capture_output=True, text=True, env=env)
    assert p.returncode == 0 and p.stdout.strip() == "fixedlam", p.stderr  # without restarts it is fine
