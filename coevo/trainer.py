"""The run loop: Triebold et al.'s generalist training with co-evolved morphology,
constraint handling and environment partitioning.

Each generation ``i`` (``p`` counts generations since the current phase began):

1. the schedule picks a training environment ``e`` of E (``incremental``: E[p mod |E|]);
2. the optimizer asks for λ genomes = 728 controller weights + the encoder's genes;
3. the encoder decodes the morphology, the constraint handler prepares it
   (penalty, repair, ...) and says which individuals are simulated;
4. every simulated individual runs one episode on ``e`` (one reset seed per
   generation, shared by the population); fitness = return − penalty;
5. the optimizer is told the handler's objective (to minimise: the one place the
   sign flips is the handler's ``objective``);
6. on validating generations the generation's best (or, with
   ``training.validation_candidate = "center"``, the search distribution's centre
   after step 5) is scored on all of V:
   g = mean over V of (return − penalty); if g beats the last entry of G it is
   appended to G (the archive);
7. with partitioning on, after ``patience`` generations without improvement of g,
   the environments on which the current generalist scores ≥ mean − std form a
   partition owned by it; they leave E and V and training restarts (a new phase,
   a fresh optimizer) on the rest, until E is empty (``coevo.partition``).

``step`` runs one generation: ``plan`` (1–3), its episodes (4), ``learn`` (5) and
``finish`` (6–7). ``run`` runs the same stages, each validation in one map with the
next generation's training episodes (``coevo.pipeline``), with the same results.

Randomness: one root ``SeedSequence(config.seed)`` and a child per component
(``coevo.seeding``). The checkpoint is ``coevo.checkpoint``'s, the run directory
``coevo.rundir``'s.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable

import numpy as np
from threadpoolctl import threadpool_limits

from coevo import budget, partition
from coevo.archive import Archive, ArchiveEntry, archive_files, atomic_write_bytes, save_archive
from coevo.checkpoint import TrainerState, check_resumable, checkpoint_bytes, read_checkpoint, records_before, resumable_override
from coevo.config import RunConfig, dump_config
from coevo.controller import N_PARAMS
from coevo.evaluation.contract import Evaluator, Job
from coevo.evaluation.pool import LocalEvaluator
from coevo.morphology import PARAM_NAMES
from coevo.normalisation import ObsStats, fold
from coevo.generation import Batch, Candidate, Episodes, Learned, Planned, finite_or_none, finite_stat, fitness_stats, repeat_prepared
from coevo.rundir import CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE, append_line, load_run_config, metrics_line
from coevo.schedules import SCHEDULES
from coevo.seeding import EPISODES, INIT, OPTIMIZER, SCHEDULE, VALIDATION, child_seed, int_seed
from coevo.terrains.suites import terrain_list

class Trainer:
    """One run: ``Trainer(config, run_dir).run()``; ``Trainer.resume(run_dir).run()``."""

    def __init__(self, config: RunConfig, run_dir: Path, *, workers: int = 1, evaluator: Evaluator | None = None) -> None:
        from coevo.constraints import build_handler
        from coevo.encoders import build_encoder

        self.config = config
        self.run_dir = Path(run_dir)
        self.root = np.random.SeedSequence(config.seed)
        self.lower, self.upper = config.morphology.lower, config.morphology.upper
        self.encoder = build_encoder(config.encoder, self.lower, self.upper)
        self.handler = build_handler(config.constraints)
        if hasattr(self.handler, "check_encoder"):
            self.handler.check_encoder(self.encoder)
        self.n_genes = N_PARAMS + int(self.encoder.n_genes)
        self.schedule = SCHEDULES.get(config.training.schedule)
        self.env_kwargs = config.env.settings()  # a Job's typed settings (AntSettings)
        self.episode_steps = config.env.episode_steps
        self.validation_steps = config.validation_episode_steps
        all_train = terrain_list(config.training.suite, config.training.terrains)
        t = config.training
        if t.validation_terrains or t.validation_suite:
            all_val = terrain_list(t.validation_suite, t.validation_terrains)
        else:
            all_val = list(all_train)
        if t.schedule == "fixed" and not t.fixed_index < len(all_train):
            raise ValueError(f"training.fixed_index must be in [0, {len(all_train)}) (got {t.fixed_index})")
        # validation seeds are fixed per environment, so g is comparable across generations
        self._val_seed = {name: int_seed(child_seed(self.root, VALIDATION, k)) for k, name in enumerate(all_val)}
        self.state = TrainerState(train_envs=all_train, val_envs=all_val)
        self.obs_stats = ObsStats()
        self.archive = Archive()
        self.optimizer = self._new_optimizer(0)
        self.evaluator = evaluator if evaluator is not None else LocalEvaluator(workers)
        self._own_evaluator = evaluator is None
        self.notes: list[str] = []  # what a resume noticed and the run goes on with (one line each)
        self.overlap = {"planned": 0, "dropped": 0}  # generations planned beside a validation (coevo.pipeline)
        self._writer = None  # run's coevo.writer.Writer while it runs

    # ------------------------------------------------------------------ set-up

    def _new_optimizer(self, phase: int):
        rng = np.random.default_rng(child_seed(self.root, INIT, phase))
        g = self.config.genome
        x0 = rng.uniform(g.init_low, g.init_high, self.n_genes)
        from coevo.strategies import from_config

        return from_config(self.config.optimizer, x0, seed=child_seed(self.root, OPTIMIZER, phase))

    def start(self) -> None:
        """Create the run directory and write the resolved config."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if (self.run_dir / CHECKPOINT_FILE).exists():
            raise FileExistsError(f"{self.run_dir}: a run is already there; resume it")
        atomic_write_bytes(self.run_dir / CONFIG_FILE, dump_config(self.config).encode())
        atomic_write_bytes(self.run_dir / METRICS_FILE, b"")  # replaces a link there, never writes through it
        save_archive(self.archive, self.run_dir, list(PARAM_NAMES))

    # ------------------------------------------------------------------ one generation

    def _decode(self, genomes: np.ndarray, generation: int):
        weights = genomes[:, :N_PARAMS]
        morph = self.encoder.decode(genomes[:, N_PARAMS:])
        prepared = self.handler.prepare(morph, self.lower, self.upper, generation)
        return weights, prepared

    def _controllers(self, genomes: np.ndarray, generation: int, norm: tuple[np.ndarray, np.ndarray] | None):
        """``(genomes, weights, prep)``: the genomes as told to the optimizer (repaired,
        where the handler writes back), the controllers that run (the observation
        statistics ``norm`` folded into layer 1) and the handler's Prepared."""
        weights, prep = self._decode(genomes, generation)
        if getattr(prep, "repaired_morph", None) is not None:
            genomes = np.concatenate([weights, self.encoder.encode(prep.repaired_morph)], axis=1)
        if norm is not None:
            weights = fold(weights, *norm)
        return genomes, weights, prep

    def _candidate(self, plan: Planned, best: int) -> Candidate:
        """The individual a validating generation scores on V (``training.validation_candidate``):
        the generation's best, or the search distribution's centre after this generation's
        update, decoded and prepared as an individual and run with the generation's statistics."""
        if self.config.training.validation_candidate == "best":
            return Candidate(plan.genomes[best], plan.weights[best:best + 1], repeat_prepared(plan.prep, best, 1))
        centre = np.array(self.optimizer.mean, dtype=np.float64)[None]
        genomes, weights, prep = self._controllers(centre, plan.generation, plan.norm)
        return Candidate(genomes[0], weights, prep)

    def _jobs(self, weights: np.ndarray, morph: np.ndarray, simulate: np.ndarray,
              terrain_seeds: list[tuple[str, int]], steps: int) -> Batch:
        """The simulated individuals' ``steps``-step episodes on each ``(terrain, seed)``,
        environment by environment: a pool deals jobs out round-robin, so each worker
        gets a share of every environment (individual by individual, with k
        environments on k workers, worker j would get environment j's episodes alone)."""
        jobs, where = [], []
        for j, (terrain, seed) in enumerate(terrain_seeds):
            for i in np.flatnonzero(simulate):
                jobs.append(Job(morph[i], weights[i], terrain, seed, self.env_kwargs, steps))
                where.append((i, j))
        return Batch(jobs, where, (len(weights), len(terrain_seeds)))

    def _obs_norm(self) -> tuple[np.ndarray, np.ndarray] | None:
        """This generation's frozen observation statistics ``(mean, std)``, or None when off."""
        cfg = self.config.obs_norm
        if not cfg.enabled:
            return None
        return self.obs_stats.mean_std(cfg.min_std)

    def step(self) -> dict[str, Any]:
        """Run one generation; return its metrics record (``run`` does the same, its
        validation episodes overlapped with the next generation's: ``coevo.pipeline``).

        The optimizer's linear algebra runs on one BLAS thread: OpenBLAS's results
        differ in the last bits with its thread count (measured: xNES's update on 2
        threads against 1 changed every generation's fitness after the first), which
        would make a run depend on the machine's cores or on ``OMP_NUM_THREADS``."""
        with threadpool_limits(limits=1, user_api="blas"):
            t0 = time.perf_counter()
            plan = self.plan(self.state.generation, self.state.phase_generation)
            learned = self.learn(plan, plan.train.gather(self.evaluator.map(plan.train.jobs)))
            val = learned.validation
            return self.finish(learned, val.gather(self.evaluator.map(val.jobs)) if val is not None else None, t0)

    def plan(self, generation: int, phase_generation: int) -> Planned:
        """Generation ``generation``'s population, asked and decoded, and its training
        episodes (not run). Changes nothing but the optimizer's sampling state."""
        st, cfg = self.state, self.config
        # k environments per generation: the schedule's picks for "generations" p·k .. p·k + k − 1
        # (k = 1: the study's one environment of generation p)
        k = cfg.training.envs_per_generation
        envs = [
            st.train_envs[self.schedule(
                phase_generation * k + j, len(st.train_envs), seed=child_seed(self.root, SCHEDULE, st.phase),
                fixed_index=cfg.training.fixed_index,
            )] for j in range(k)
        ]
        norm = self._obs_norm()
        genomes, weights, prep = self._controllers(np.array(self.optimizer.ask(), dtype=np.float64), generation, norm)
        seeds = [int_seed(child_seed(self.root, EPISODES, generation))] + [
            int_seed(child_seed(self.root, EPISODES, generation, j)) for j in range(1, k)
        ]
        train = self._jobs(weights, prep.simulate_morph, prep.simulate, list(zip(envs, seeds)), self.episode_steps)
        return Planned(generation, st.phase, envs, genomes, weights, prep, norm, train)

    def validating(self, generation: int) -> bool:
        t = self.config.training
        return generation >= t.validate_from and (generation - t.validate_from) % t.validate_every == 0

    def learn(self, plan: Planned, train: Episodes) -> Learned:
        """Tell the optimizer the training episodes' objective; the observation
        statistics take them in; the generation's best and, on a validating
        generation, its validation episodes (not run)."""
        returns = train.returns.mean(axis=1)  # k = 1: the one episode's return
        values = np.asarray(self.handler.objective(returns, plan.prep), dtype=np.float64)
        self.optimizer.tell(plan.genomes, values)
        scores = np.asarray(self.handler.score(returns, plan.prep), dtype=np.float64)
        best = int(np.argmin(values))
        if plan.norm is not None:  # the next generation's statistics include this one's training episodes
            for r in train.results:
                if r.reason != "non_finite":  # the states before a blow-up would inflate the std for good
                    self.obs_stats.add(r.steps, r.obs_sum, r.obs_sq)
        val, cand = None, None
        if self.validating(plan.generation):
            vs = [(v, self._val_seed[v]) for v in self.state.val_envs]
            cand = self._candidate(plan, best)
            val = self._jobs(cand.weights, cand.prep.simulate_morph, cand.prep.simulate, vs, self.validation_steps)
        return Learned(plan, train, returns, scores, best, float(self.optimizer.sigma), val, cand)

    def finish(self, learned: Learned, val: Episodes | None, t0: float) -> dict[str, Any]:
        """The generation's validation (the archive), counters, record and partitioning."""
        st, cfg = self.state, self.config
        plan, train, best, prep = learned.plan, learned.train, learned.best, learned.plan.prep
        n_eval, n_steps = train.n, train.steps
        g = None
        val_distance = np.nan
        added = False
        if val is not None:
            n_eval, n_steps = n_eval + val.n, n_steps + val.steps
            # score each validation return as the handler scores a return (return − penalty)
            cand = learned.candidate
            per_env = np.asarray(self.handler.score(val.returns[0], repeat_prepared(cand.prep, 0, len(st.val_envs))),
                                 dtype=np.float64)
            val_distance = finite_stat(np.median, val.distances[0])
            g = float(np.mean(per_env))
            if math.isfinite(g) and (st.best_g is None or g > st.best_g):
                added = True
                st.best_g = g
                st.since_improvement = 0
                self.archive.entries.append(
                    ArchiveEntry(
                        index=len(self.archive.entries),
                        phase=st.phase,
                        generation=st.generation,
                        score=g,
                        scores={v: float(s) for v, s in zip(st.val_envs, per_env)},
                        distances={v: float(d) for v, d in zip(st.val_envs, val.distances[0])},
                        morphology=np.array(cand.prep.simulate_morph[0]),
                        weights=np.array(cand.weights[0]),
                        genome=np.array(cand.genome),
                        penalty=float(cand.prep.penalty[0]),
                        obs_mean=None if plan.norm is None else plan.norm[0].copy(),
                        obs_std=None if plan.norm is None else plan.norm[1].copy(),
                    )
                )
        if st.generation >= cfg.training.validate_from and not added:
            st.since_improvement += 1
        st.evaluations += n_eval
        st.env_steps += n_steps
        record = {
            "generation": st.generation,
            "phase": st.phase,
            "train_env": plan.envs[0],
            **({"train_envs": plan.envs} if len(plan.envs) > 1 else {}),
            # statistics of the finite scores (−inf: not feasible under multiobjective,
            # or uncompilable); null when there are none
            **fitness_stats(learned.scores),
            "best_return": finite_or_none(learned.returns[best]),
            "best_distance": finite_or_none(finite_stat(np.mean, train.distances[best])),
            "generalist_score": g if g is not None and math.isfinite(g) else None,
            "validation_distance": finite_or_none(val_distance) if val is not None else None,
            "validated": val is not None,
            "archive_added": added,
            "archive_size": len(self.archive.phase_entries(st.phase)),
            "partitions": len(self.archive.partitions),
            "evaluations": n_eval,
            "env_steps": n_steps,
            "total_evaluations": st.evaluations,
            "total_env_steps": st.env_steps,
            "sigma": learned.sigma,
            "feasible": int(np.sum(prep.violation <= 0)),
        }
        st.generation += 1
        st.phase_generation += 1
        self._maybe_partition(record)
        wall = time.perf_counter() - t0
        st.wall_s += wall
        record["wall_s"] = wall
        return record

    def _maybe_partition(self, record: dict[str, Any]) -> None:
        taken = partition.take(self.state, self.archive, self.config.training.partition)
        if taken is None:
            return
        record["partitioned"] = taken
        if not self.state.finished:
            self.optimizer = self._new_optimizer(self.state.phase)

    # ------------------------------------------------------------------ budgets

    def budget_reason(self) -> str | None:
        """The reason the run ends now (a recorded finish, or a budget limit reached), or None."""
        return self.state.stop_reason if self.state.finished else budget.exhausted(self.config.budget, self.state)

    def fraction_done(self) -> float:
        return budget.fraction_done(self.config.budget, self.state)

    # ------------------------------------------------------------------ the loop

    def run(self, on_generation: Callable[["Trainer", dict[str, Any]], None] | None = None) -> str:
        """Run until a budget (or partitioning) ends the run; returns the reason
        (``coevo.pipeline``: the generations of ``step``, validation overlapped; the
        run files written beside it, ``coevo.writer``)."""
        from coevo import pipeline
        from coevo.writer import Writer

        self._writer = Writer()
        try:
            try:
                reason = pipeline.run(self, on_generation)
            finally:  # what was queued reaches the disk, however the loop ended
                writer, self._writer = self._writer, None
                writer.close(raise_error=False)
            writer.close()
            if not self.state.finished:
                self.state.finished, self.state.stop_reason = True, reason
                self.save_checkpoint()
            save_archive(self.archive, self.run_dir, list(PARAM_NAMES))
            return reason
        finally:
            if self._own_evaluator:
                self.evaluator.close()

    def after_generation(self, record: dict[str, Any], stop: str | None, optimizer_state: dict | None = None) -> None:
        """A finished generation's files: its metrics record, the archive when it
        changed, the checkpoint (every ``checkpoint_every`` generations and at the stop,
        ``stop`` recorded; ``optimizer_state``: the optimizer's as of now, when it has
        since been asked for the next generation). Serialised now; written now, or in
        this order by ``run``'s writer."""
        write = self._writer.put if self._writer is not None else _call
        write(append_line, self.run_dir / METRICS_FILE, metrics_line(record))
        if record["archive_added"] or "partitioned" in record:
            for name, data in archive_files(self.archive, list(PARAM_NAMES)):
                write(atomic_write_bytes, self.run_dir / name, data)
        if stop is not None:
            self.state.finished, self.state.stop_reason = True, stop
        if stop is not None or self.state.generation % self.config.checkpoint_every == 0:
            write(atomic_write_bytes, self.run_dir / CHECKPOINT_FILE, self._checkpoint(optimizer_state))

    # ------------------------------------------------------------------ checkpoint

    def save_checkpoint(self, optimizer_state: dict | None = None) -> None:
        """Write ``checkpoint.npz`` atomically (``coevo.checkpoint``)."""
        atomic_write_bytes(self.run_dir / CHECKPOINT_FILE, self._checkpoint(optimizer_state))

    def _checkpoint(self, optimizer_state: dict | None) -> bytes:
        self.state.obs_stats = self.obs_stats.to_json() if self.config.obs_norm.enabled else None
        optimizer = optimizer_state if optimizer_state is not None else self.optimizer.state_dict()
        return checkpoint_bytes(config=self.config.model_dump(mode="json"), trainer=asdict(self.state),
                                optimizer=optimizer, archive=self.archive, param_names=list(PARAM_NAMES))

    @classmethod
    def resume(cls, run_dir: Path, *, workers: int = 1, overrides: list[str] | None = None, evaluator: Evaluator | None = None) -> "Trainer":
        """Rebuild a run from its directory (config, checkpoint, metrics).

        ``overrides`` may change only ``budget.*`` (to extend a run)."""
        from coevo.checkpoint import restore_optimizer
        from coevo.config import ConfigError

        run_dir = Path(run_dir)
        for o in overrides or []:
            if not resumable_override(o):
                raise ConfigError(f"{o}: a resumed run may change only budget.*")
        config = load_run_config(run_dir, overrides)
        if not (run_dir / CHECKPOINT_FILE).is_file():
            raise FileNotFoundError(f"{run_dir}: no {CHECKPOINT_FILE}, nothing to resume (nothing was changed)")
        ck = read_checkpoint(run_dir / CHECKPOINT_FILE)
        if ck.config is not None:
            check_resumable(ck.config, config.model_dump(mode="json"), CONFIG_FILE)
        trainer = cls(config, run_dir, workers=workers, evaluator=evaluator)
        trainer.optimizer = restore_optimizer(ck.optimizer, run_dir / CHECKPOINT_FILE, trainer.n_genes)
        trainer.archive = ck.archive
        trainer.state = st = TrainerState(**ck.trainer)
        if st.obs_stats is not None:
            trainer.obs_stats = ObsStats.from_json(st.obs_stats)
        if st.finished and budget.exhausted_unfinished(config.budget, st) is None:
            st.finished, st.stop_reason = False, None  # the budget was extended
        # metrics past the checkpoint belong to generations that will be re-run
        keep, note = records_before(run_dir / METRICS_FILE, st.generation)
        trainer.notes = [note] if note else []
        if overrides:  # only once everything loaded: a failed resume changes nothing
            atomic_write_bytes(run_dir / CONFIG_FILE, dump_config(config).encode())
        atomic_write_bytes(run_dir / METRICS_FILE, "".join(l + "\n" for l in keep).encode())
        save_archive(trainer.archive, run_dir, list(PARAM_NAMES))
        return trainer


def _call(fn: Callable[..., Any], *args: Any) -> None:
    fn(*args)
