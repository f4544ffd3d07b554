"""The algorithm: Triebold et al.'s generalist training with co-evolved morphology,
constraint handling and environment partitioning, one generation at a time. No
files, no evaluator: ``coevo.run.trainer`` runs the episodes, writes the run files and
resumes.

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
   after step 5) is scored on all of V: g = mean over V of (return − penalty); the
   archive appends it to G if g is finite and beats the current phase's last entry
   (the first of a phase needs only be finite): ``Archive.offer``;
7. with partitioning on, after ``patience`` generations without an append, the
   environments on which the phase's generalist scores ≥ mean − std form a
   partition owned by it; they leave E and V and training restarts (a new phase,
   a fresh optimizer) on the rest, until E is empty (``coevo.run.partition``);
8. with restarts on instead, after ``training.restart.patience`` generations
   without an append, the search restarts (IPOP-style): a fresh optimizer, σ at
   ``sigma0``, λ × ``popsize_factor``, its mean the generalist's genome or a fresh
   draw; E, V and the archive stay (``coevo.run.restart``).

``plan`` is 1–3 and the training episodes' jobs (4), ``learn`` 5 and the
validation's jobs, ``finish`` 6–8 and the generation's metrics record.

Randomness: one root ``SeedSequence(config.seed)`` and a child per component
(``coevo.run.seeding``).
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coevo.run import budget, partition, restart
from coevo.run.archive import Archive, ArchiveEntry
from coevo.run.checkpoint import Checkpoint, TrainerState, checkpoint_bytes, restore_optimizer
from coevo.config import RunConfig
from coevo.body.controller import N_PARAMS
from coevo.evaluation.contract import Job
from coevo.run.generation import Batch, Candidate, Episodes, Learned, Planned, finite_or_none, finite_stat, fitness_stats, repeat_prepared
from coevo.body.morphology import PARAM_NAMES
from coevo.run.normalisation import ObsStats, fold
from coevo.run.schedules import SCHEDULES
from coevo.run.seeding import EPISODES, INIT, OPTIMIZER, SCHEDULE, VALIDATION, child_seed, int_seed, search_key
from coevo.terrains.suites import terrain_list


@dataclass(frozen=True)
class Snapshot:
    """The optimizer before a speculative ask (``Algorithm.snapshot``): the object asked and its state then."""

    optimizer: Any
    state: dict[str, Any]


class Algorithm:
    """One run's algorithm and its state: ``plan``, ``learn``, ``finish`` per generation."""

    def __init__(self, config: RunConfig) -> None:
        from coevo.constraints import build_handler
        from coevo.encoders import build_encoder

        self.config = config
        self.root = np.random.SeedSequence(config.seed)
        self.lower, self.upper = config.morphology.lower, config.morphology.upper
        self.encoder = build_encoder(config.encoder, self.lower, self.upper)
        self.handler = build_handler(config.constraints)
        if hasattr(self.handler, "check_encoder"):
            self.handler.check_encoder(self.encoder)
        self.n_genes = N_PARAMS + int(self.encoder.n_genes)
        self.schedule = SCHEDULES.get(config.training.schedule)
        self.settings = config.env.settings()  # a Job's typed settings (AntSettings)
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
        self.val_seed = {name: int_seed(child_seed(self.root, VALIDATION, k)) for k, name in enumerate(all_val)}
        self.state = TrainerState(train_envs=all_train, val_envs=all_val)
        self.obs_stats = ObsStats()
        self.archive = Archive()
        self.optimizer = self._new_optimizer(0)

    def _new_optimizer(self, phase: int, restarts: int = 0):
        """The optimizer of ``phase``'s search number ``restarts`` (0: the phase's first,
        its mean drawn from the initial genes; a restart's: ``coevo.run.restart``)."""
        from coevo.strategies import from_config

        key, g, rc = search_key(phase, restarts), self.config.genome, self.config.training.restart
        if restarts and rc.start == "generalist":
            x0 = np.array(self.archive.phase_entries(phase)[-1].genome, dtype=np.float64)
        else:
            x0 = np.random.default_rng(child_seed(self.root, INIT, *key)).uniform(g.init_low, g.init_high, self.n_genes)
            if g.body_start is not None:  # the weights as drawn; the body given
                x0[N_PARAMS:] = self.encoder.encode(np.array([g.body_start], dtype=np.float64))[0]
        config = self.config.optimizer
        if restarts:  # λ grows from the replaced search's; σ starts again at sigma0
            config = restart.grown(config, self.optimizer.popsize, rc.popsize_factor)
        return from_config(config, x0, seed=child_seed(self.root, OPTIMIZER, *key))

    # ------------------------------------------------------------------ one generation

    def _controllers(self, genomes: np.ndarray, generation: int, norm: tuple[np.ndarray, np.ndarray] | None):
        """``(genomes, weights, prep)``: the genomes as told to the optimizer (repaired,
        where the handler writes back), the controllers that run (the observation
        statistics ``norm`` folded into layer 1) and the handler's Prepared."""
        weights = genomes[:, :N_PARAMS]
        prep = self.handler.prepare(self.encoder.decode(genomes[:, N_PARAMS:]), self.lower, self.upper, generation)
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
                jobs.append(Job(morph[i], weights[i], terrain, seed, self.settings, steps))
                where.append((i, j))
        return Batch(jobs, where, (len(weights), len(terrain_seeds)))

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
        # this generation's frozen observation statistics (mean, std), or None when off
        norm = self.obs_stats.mean_std(cfg.obs_norm.min_std) if cfg.obs_norm.enabled else None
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
            vs = [(v, self.val_seed[v]) for v in self.state.val_envs]
            cand = self._candidate(plan, best)
            val = self._jobs(cand.weights, cand.prep.simulate_morph, cand.prep.simulate, vs, self.validation_steps)
        return Learned(plan, train, returns, scores, best, float(self.optimizer.sigma), val, cand)

    def finish(self, learned: Learned, val: Episodes | None, t0: float) -> dict[str, Any]:
        """The generation's validation offered to the archive, its counters, its
        metrics record and partitioning; ``t0``: when the generation began (``wall_s``)."""
        st, cfg = self.state, self.config
        plan, train, best, prep = learned.plan, learned.train, learned.best, learned.plan.prep
        n_eval, n_steps = train.n, train.steps
        g, entry = None, None
        val_distance = np.nan
        if val is not None:
            n_eval, n_steps = n_eval + val.n, n_steps + val.steps
            # score each validation return as the handler scores a return (return − penalty)
            cand = learned.candidate
            per_env = np.asarray(self.handler.score(val.returns[0], repeat_prepared(cand.prep, 0, len(st.val_envs))),
                                 dtype=np.float64)
            val_distance = finite_stat(np.median, val.distances[0])
            g = float(np.mean(per_env))
            entry = ArchiveEntry(
                index=-1,  # the archive numbers what it appends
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
        added = self.archive.offer(entry, count=st.generation >= cfg.training.validate_from)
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
            # with restarts on: the restarts before this generation's search, and its λ
            **({"restarts": st.restarts, "popsize": len(plan.genomes)} if cfg.training.restart.enabled else {}),
        }
        st.generation += 1
        st.phase_generation += 1
        self._maybe_partition(record)
        self._maybe_restart()
        wall = time.perf_counter() - t0
        st.wall_s += wall
        record["wall_s"] = wall
        return record

    def _maybe_partition(self, record: dict[str, Any]) -> None:
        phase = self.state.phase
        taken = partition.choose(self.archive, phase, self.state.val_envs, self.config.training.partition)
        if taken is None:
            return
        more = partition.advance(self.state, taken)
        self.archive.close_phase(phase, taken, more=more)
        record["partitioned"] = taken
        if more:
            self.optimizer = self._new_optimizer(self.state.phase)

    def _maybe_restart(self) -> None:
        st = self.state
        if restart.due(self.archive, st.phase, st.restarts, self.config.training.restart):
            st.restarts += 1
            self.optimizer = self._new_optimizer(st.phase, st.restarts)
            self.archive.since_improvement = 0  # the new search has its own patience

    # ------------------------------------------------------------------ the run's end

    def budget_reason(self) -> str | None:
        """The reason the run ends now (a recorded finish, or a budget limit reached), or None."""
        return self.state.stop_reason if self.state.finished else budget.exhausted(self.config.budget, self.state)

    def may_continue(self, learned: Learned) -> bool:
        """False when the run surely ends after ``learned``'s generation (its generation
        limit): planning the next one would be wasted. Other limits are known only after
        its validation."""
        cap = self.config.budget.generations
        return cap is None or learned.plan.generation + 1 < cap

    def fraction_done(self) -> float:
        return budget.fraction_done(self.config.budget, self.state)

    def end(self, reason: str) -> None:
        """Record that the run ends here, for ``reason``."""
        self.state.finished, self.state.stop_reason = True, reason

    # ------------------------------------------------------------------ speculation, checkpoint

    def snapshot(self) -> Snapshot:
        """The optimizer as it is, before a speculative ``plan`` asks it."""
        return Snapshot(self.optimizer, copy.deepcopy(self.optimizer.state_dict()))

    def rewind(self, snap: Snapshot) -> None:
        """Undo the ask after ``snap`` (a planned generation dropped), unless partitioning
        or a restart has since replaced the optimizer with a new search's."""
        from coevo.strategies import from_state

        if self.optimizer is snap.optimizer:
            self.optimizer = from_state(snap.state)  # as if it had never been asked

    def checkpoint_bytes(self, optimizer_state: dict | None = None) -> bytes:
        """The checkpoint of the run as of now (``coevo.run.checkpoint``); ``optimizer_state``:
        the optimizer's, when it has since been asked for the next generation."""
        self.state.obs_stats = self.obs_stats.to_json() if self.config.obs_norm.enabled else None
        optimizer = optimizer_state if optimizer_state is not None else self.optimizer.state_dict()
        return checkpoint_bytes(config=self.config.model_dump(mode="json"), trainer=asdict(self.state),
                                optimizer=optimizer, archive=self.archive, param_names=list(PARAM_NAMES))

    def restore(self, ck: Checkpoint, path: Path) -> None:
        """Take up the state a checkpoint (read from ``path``) holds: optimizer,
        archive, counters, observation statistics; a finished run whose budget was
        since extended is unfinished."""
        self.optimizer = restore_optimizer(ck.optimizer, path, self.n_genes)
        self.archive = ck.archive
        self.state = st = TrainerState(**ck.trainer)
        if st.obs_stats is not None:
            self.obs_stats = ObsStats.from_json(st.obs_stats)
        if st.finished and budget.exhausted_unfinished(self.config.budget, st) is None:
            st.finished, st.stop_reason = False, None  # the budget was extended
