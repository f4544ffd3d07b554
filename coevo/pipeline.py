"""The run loop (``Trainer.run``): each generation's validation episodes run in one
``map`` with the next generation's training episodes.

A generation is: plan (ask, decode), its training episodes, learn (tell), and on a
validating generation its best's validation episodes, then finish (the archive,
the counters, partitioning). Run one after the other, every validating generation
has two barriers: the workers wait for the last training episode, then for the
last validation episode (the quickstart validates 2 episodes every generation: a
worker idles whenever they differ in length).

The next generation's population depends only on the optimizer after this
generation's tell and on the observation statistics after its training episodes;
validation only touches the archive, the partitioning and the stop decision. So
generation i+1 is planned before generation i's validation is known, and its
training episodes run in the same map as that validation. When generation i ends
the run (a budget) or its phase (partitioning), the planned generation is dropped:
the optimizer is restored from a snapshot taken before the speculative ask (or
replaced by the new phase's), and its episodes are wasted. The checkpoint written
after generation i holds the optimizer as it was before the ask. An episode
depends only on its job, so the archive, metrics and checkpoints are bit for bit
those of ``Trainer.step`` in a loop (tests/test_pipeline.py), times aside: a
validating generation's ``wall_s`` includes the next generation's training episodes
that ran in its map (the sum over generations is the run's).
"""

from __future__ import annotations

import copy
import time
from typing import TYPE_CHECKING, Any, Callable

from threadpoolctl import threadpool_limits

if TYPE_CHECKING:
    from coevo.generation import Learned, Planned
    from coevo.trainer import Trainer

OnGeneration = Callable[["Trainer", dict[str, Any]], None]


def run(tr: "Trainer", on_generation: OnGeneration | None = None) -> str:
    """Run ``tr`` until a budget (or partitioning) ends it; returns the reason."""
    with threadpool_limits(limits=1, user_api="blas"):  # see Trainer.step
        reason = tr.budget_reason()
        if reason is not None:
            return reason
        st = tr.state
        t0 = time.perf_counter()
        learned = _train(tr, tr.plan(st.generation, st.phase_generation))
        while True:
            val = learned.validation
            nxt, snapshot, asked = None, None, None
            if val is not None and _may_continue(tr, learned):
                snapshot, asked = copy.deepcopy(tr.optimizer.state_dict()), tr.optimizer
                nxt = tr.plan(learned.plan.generation + 1, st.phase_generation + 1)
            jobs = (val.jobs if val is not None else []) + (nxt.train.jobs if nxt is not None else [])
            results = tr.evaluator.map(jobs) if jobs else []
            n = len(val.jobs) if val is not None else 0
            record = tr.finish(learned, val.gather(results[:n]) if val is not None else None, t0)
            t0 = time.perf_counter()
            stop = tr.budget_reason()
            kept = nxt is not None and stop is None and st.phase == nxt.phase
            tr.overlap["planned"] += nxt is not None
            tr.overlap["dropped"] += nxt is not None and not kept
            if nxt is not None and not kept and tr.optimizer is asked:
                from coevo.strategies import from_state

                tr.optimizer = from_state(snapshot)  # as if it had never been asked
            tr.after_generation(record, stop, optimizer_state=snapshot if kept else None)
            if on_generation is not None:
                on_generation(tr, record)
            if stop is not None:
                return stop
            if kept:
                learned = tr.learn(nxt, nxt.train.gather(results[n:]))
            else:
                learned = _train(tr, tr.plan(st.generation, st.phase_generation))


def _train(tr: "Trainer", plan: "Planned") -> "Learned":
    return tr.learn(plan, plan.train.gather(tr.evaluator.map(plan.train.jobs)))


def _may_continue(tr: "Trainer", learned: "Learned") -> bool:
    """False when the run surely ends after this generation (its generation limit):
    planning the next one would be wasted. Other limits are known only after the
    validation; a plan they drop costs one generation's training episodes."""
    cap = tr.config.budget.generations
    return cap is None or learned.plan.generation + 1 < cap
