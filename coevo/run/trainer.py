"""The run loop: ``Trainer(config, run_dir).run()``, ``Trainer.resume(run_dir).run()``.

The algorithm of one generation (plan, learn, finish) is ``coevo.run.algorithm``'s; the
``Trainer`` runs it: it owns the evaluator that runs the episodes, the writer of the
run files (``coevo.run.writer``), the overlap of each validation with the next
generation's training, the checkpoints and the resume. The checkpoint's layout is
``coevo.run.checkpoint``'s, the run directory ``coevo.run.rundir``'s.

**The overlap.** Run one after the other, every validating generation has two
barriers: the workers wait for the last training episode, then for the last
validation episode (the quickstart validates 2 episodes every generation: a worker
idles whenever they differ in length). The next generation's population depends
only on the optimizer after this generation's tell and on the observation
statistics after its training episodes; validation only touches the archive, the
partitioning and the stop decision. So ``run`` plans generation i+1 before
generation i's validation is known, and runs its training episodes in the same map
as that validation. When generation i ends the run (a budget) or its search
(partitioning's new phase, a restart), the planned generation is dropped: the
optimizer is restored from a snapshot taken before the speculative ask (or replaced
by the new search's), and its episodes are wasted. The checkpoint written after generation i holds the optimizer
as it was before the ask. An episode depends only on its job, so the archive,
metrics and checkpoints are bit for bit those of ``step`` (the same loop with the
overlap off) one generation after the other (tests/run/test_pipeline.py), times aside:
a validating generation's ``wall_s`` includes the next generation's training
episodes that ran in its map (the sum over generations is the run's).

The optimizer's linear algebra runs on one BLAS thread: OpenBLAS's results differ
in the last bits with its thread count (measured: xNES's update on 2 threads
against 1 changed every generation's fitness after the first), which would make a
run depend on the machine's cores or on ``OMP_NUM_THREADS``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable, Iterator

from threadpoolctl import threadpool_limits

from coevo.run.algorithm import Algorithm
from coevo.files import atomic_write_bytes
from coevo.run.archive import Archive, archive_files, save_archive
from coevo.run.checkpoint import TrainerState, check_resumable, read_checkpoint, records_before, resumable_override
from coevo.config import RunConfig, dump_config
from coevo.evaluation.contract import Evaluator
from coevo.evaluation.pool import LocalEvaluator
from coevo.run.generation import Learned, Planned
from coevo.body.morphology import PARAM_NAMES
from coevo.files import append_line
from coevo.run.load import load_run_config
from coevo.run.rundir import CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE, metrics_line
from coevo.run.writer import Writer

OnGeneration = Callable[["Trainer", dict[str, Any]], None]


class Trainer:
    """One run in its directory: the algorithm (``self.algorithm``), the evaluator,
    the run files."""

    def __init__(self, config: RunConfig, run_dir: Path, *, workers: int = 1, evaluator: Evaluator | None = None) -> None:
        self.algorithm = Algorithm(config)
        self.run_dir = Path(run_dir)
        self.evaluator = evaluator if evaluator is not None else LocalEvaluator(workers)
        self._own_evaluator = evaluator is None
        self.notes: list[str] = []  # what a resume noticed and the run goes on with (one line each)
        self.overlap = {"planned": 0, "dropped": 0}  # generations planned beside a validation
        self._writer: Writer | None = None  # while ``run`` runs

    # the algorithm's parts that callers read (the CLI's progress and summary, tests)
    @property
    def config(self) -> RunConfig:
        return self.algorithm.config

    @property
    def state(self) -> TrainerState:
        return self.algorithm.state

    @property
    def archive(self) -> Archive:
        return self.algorithm.archive

    @property
    def optimizer(self) -> Any:
        return self.algorithm.optimizer

    @property
    def n_genes(self) -> int:
        return self.algorithm.n_genes

    @property
    def lower(self) -> Any:
        return self.algorithm.lower

    @property
    def upper(self) -> Any:
        return self.algorithm.upper

    @property
    def _val_seed(self) -> dict[str, int]:
        return self.algorithm.val_seed

    def plan(self, generation: int, phase_generation: int) -> Planned:
        return self.algorithm.plan(generation, phase_generation)

    def budget_reason(self) -> str | None:
        return self.algorithm.budget_reason()

    def fraction_done(self) -> float:
        return self.algorithm.fraction_done()

    def start(self) -> None:
        """Create the run directory and write the resolved config."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if (self.run_dir / CHECKPOINT_FILE).exists():
            raise FileExistsError(f"{self.run_dir}: a run is already there; resume it")
        atomic_write_bytes(self.run_dir / CONFIG_FILE, dump_config(self.config).encode())
        atomic_write_bytes(self.run_dir / METRICS_FILE, b"")  # replaces a link there, never writes through it
        save_archive(self.archive, self.run_dir, list(PARAM_NAMES))

    # ------------------------------------------------------------------ the loop

    def _generations(self, overlap: bool) -> Iterator[tuple[dict[str, Any], str | None, dict | None]]:
        """The loop: per generation ``(record, stop, optimizer_state)``, once it is
        finished (``stop``: the reason the run ends after it, or None;
        ``optimizer_state``: the optimizer's before the next generation's ask, when
        that ask already happened). With ``overlap``, a validation's map also runs
        the next generation's training episodes (module docstring). The caller
        writes the generation's files before asking for the next."""
        algo = self.algorithm
        t0 = time.perf_counter()
        learned = self._train(algo.plan(algo.state.generation, algo.state.phase_generation))
        while True:
            val = learned.validation
            nxt, snap = None, None
            if overlap and val is not None and algo.may_continue(learned):
                snap = algo.snapshot()
                nxt = algo.plan(learned.plan.generation + 1, algo.state.phase_generation + 1)
            jobs = (val.jobs if val is not None else []) + (nxt.train.jobs if nxt is not None else [])
            results = self.evaluator.map(jobs) if jobs else []
            n = len(val.jobs) if val is not None else 0
            record = algo.finish(learned, val.gather(results[:n]) if val is not None else None, t0)
            t0 = time.perf_counter()
            stop = algo.budget_reason()
            # kept unless the run ends or a new search (a partition's phase, a restart) replaced the optimizer
            kept = nxt is not None and stop is None and algo.optimizer is snap.optimizer
            self.overlap["planned"] += nxt is not None
            self.overlap["dropped"] += nxt is not None and not kept
            if nxt is not None and not kept:
                algo.rewind(snap)
            yield record, stop, snap.state if kept else None
            if stop is not None:
                return
            if kept:
                learned = algo.learn(nxt, nxt.train.gather(results[n:]))
            else:
                learned = self._train(algo.plan(algo.state.generation, algo.state.phase_generation))

    def _train(self, plan: Planned) -> Learned:
        return self.algorithm.learn(plan, plan.train.gather(self.evaluator.map(plan.train.jobs)))

    def step(self) -> dict[str, Any]:
        """Run one generation, the loop's with the overlap off; return its metrics
        record (no file is written: ``after_generation`` writes them)."""
        with threadpool_limits(limits=1, user_api="blas"):  # module docstring
            generations = self._generations(overlap=False)
            record, _, _ = next(generations)
            generations.close()
        return record

    def run(self, on_generation: OnGeneration | None = None) -> str:
        """Run until a budget (or partitioning) ends the run, validation overlapped;
        returns the reason. Each generation's files are written (``after_generation``)
        beside the loop by a ``coevo.run.writer.Writer``, then ``on_generation(self, record)``."""
        self._writer = Writer()
        try:
            try:
                reason = self._loop(on_generation)
            finally:  # what was queued reaches the disk, however the loop ended
                writer, self._writer = self._writer, None
                writer.close(raise_error=False)
            writer.close()
            if not self.state.finished:
                self.algorithm.end(reason)
                self.save_checkpoint()
            save_archive(self.archive, self.run_dir, list(PARAM_NAMES))
            return reason
        finally:
            if self._own_evaluator:
                self.evaluator.close()

    def _loop(self, on_generation: OnGeneration | None) -> str:
        with threadpool_limits(limits=1, user_api="blas"):  # module docstring
            reason = self.budget_reason()
            if reason is not None:
                return reason
            for record, stop, optimizer_state in self._generations(overlap=True):
                self.after_generation(record, stop, optimizer_state=optimizer_state)
                if on_generation is not None:
                    on_generation(self, record)
                if stop is not None:
                    return stop
        raise AssertionError("the loop ends with a stop")  # pragma: no cover

    # ------------------------------------------------------------------ files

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
            self.algorithm.end(stop)
        if stop is not None or self.state.generation % self.config.checkpoint_every == 0:
            write(atomic_write_bytes, self.run_dir / CHECKPOINT_FILE, self.algorithm.checkpoint_bytes(optimizer_state))

    def save_checkpoint(self, optimizer_state: dict | None = None) -> None:
        """Write ``checkpoint.npz`` atomically (``coevo.run.checkpoint``)."""
        atomic_write_bytes(self.run_dir / CHECKPOINT_FILE, self.algorithm.checkpoint_bytes(optimizer_state))

    @classmethod
    def resume(cls, run_dir: Path, *, workers: int = 1, overrides: list[str] | None = None, evaluator: Evaluator | None = None) -> "Trainer":
        """Rebuild a run from its directory (config, checkpoint, metrics).

        ``overrides`` may change only ``budget.*`` (to extend a run). Every seed but
        the optimizer's is re-derived from the config (``coevo.run.seeding``); the
        optimizer (its RNG included), the archive and the counters come from the
        checkpoint; the metrics of generations after it are dropped (they run again)."""
        from coevo.config import ConfigError

        run_dir = Path(run_dir)
        for o in overrides or []:
            if not resumable_override(o):
                raise ConfigError(f"{o}: a resumed run may change only budget.*")
        config = load_run_config(run_dir, overrides)
        if not (run_dir / CHECKPOINT_FILE).is_file():
            raise FileNotFoundError(f"{run_dir}: no {CHECKPOINT_FILE}, nothing to resume (nothing was changed)")
        ck = read_checkpoint(run_dir / CHECKPOINT_FILE)
        check_resumable(ck.config, config.model_dump(mode="json"), CONFIG_FILE)
        trainer = cls(config, run_dir, workers=workers, evaluator=evaluator)
        trainer.algorithm.restore(ck, run_dir / CHECKPOINT_FILE)
        # metrics past the checkpoint belong to generations that will be re-run
        keep, note = records_before(run_dir / METRICS_FILE, trainer.state.generation)
        trainer.notes = [note] if note else []
        if overrides:  # only once everything loaded: a failed resume changes nothing
            atomic_write_bytes(run_dir / CONFIG_FILE, dump_config(config).encode())
        atomic_write_bytes(run_dir / METRICS_FILE, "".join(l + "\n" for l in keep).encode())
        save_archive(trainer.archive, run_dir, list(PARAM_NAMES))
        return trainer


def _call(fn: Callable[..., Any], *args: Any) -> None:
    fn(*args)
