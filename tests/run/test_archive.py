"""The archive decides (``Archive.offer``): what enters G, what its counter counts,
and what its files hold."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest

from coevo.run.archive import Archive, ArchiveEntry, archive_files
from coevo.body.morphology import PARAM_NAMES


def entry(score: float, phase: int = 0, generation: int = 0) -> ArchiveEntry:
    return ArchiveEntry(index=-1, phase=phase, generation=generation, score=score, scores={"flat": score},
                        morphology=np.full(16, 0.2), weights=np.full(728, score if math.isfinite(score) else 0.0),
                        genome=np.zeros(730))


def test_a_candidate_enters_only_above_the_phase_best():
    a = Archive()
    assert a.best_score(0) is None
    assert a.offer(entry(-5.0))  # the phase's first finite score needs beat nothing
    assert not a.offer(entry(-5.0))  # equal is no improvement
    assert not a.offer(entry(-6.0))
    assert a.offer(entry(-4.5))
    assert [e.score for e in a.entries] == [-5.0, -4.5] and a.best_score(0) == -4.5
    assert [e.index for e in a.entries] == [0, 1]  # the archive numbers what it appends


@pytest.mark.parametrize("score", [math.nan, -math.inf, math.inf])
def test_a_non_finite_score_never_enters(score: float):
    a = Archive()
    assert not a.offer(entry(score))
    assert not a.entries and a.since_improvement == 1


def test_a_new_phase_does_not_compete_with_the_last():
    a = Archive()
    a.offer(entry(10.0, phase=0))
    a.close_phase(0, ["flat"], more=True)
    assert a.best_score(1) is None
    assert a.offer(entry(-3.0, phase=1))  # below phase 0's best, and still the phase's first
    assert a.best_score(1) == -3.0 and a.best_score(0) == 10.0
    assert not a.offer(entry(-3.5, phase=1))  # the new phase's own best is the bar now


def test_the_counter_counts_generations_without_an_append():
    a = Archive()
    assert not a.offer(None, count=False) and a.since_improvement == 0  # before validate_from
    a.offer(None)
    a.offer(entry(math.nan))
    assert a.since_improvement == 2
    a.offer(entry(1.0))
    assert a.since_improvement == 0
    a.offer(entry(0.5))
    a.offer(None)
    assert a.since_improvement == 2


def test_random_offers_keep_the_running_maximum():
    """Against a plain reference: an offer enters iff it beats every score offered
    before in its phase; within a phase G's scores rise strictly."""
    rng = np.random.default_rng(3)
    a = Archive()
    best: dict[int, float] = {}
    phase, since = 0, 0
    for gen in range(300):
        if gen in (100, 200):
            a.close_phase(phase, [f"t{phase}"], more=True)
            phase, since = phase + 1, 0
        score = float(rng.choice([rng.normal(), math.nan, -math.inf])) if rng.random() < 0.2 else float(rng.normal(gen / 50))
        want = math.isfinite(score) and score > best.get(phase, -math.inf)
        assert a.offer(entry(score, phase, gen)) == want
        if want:
            best[phase], since = score, 0
        else:
            since += 1
        assert a.since_improvement == since
    for p in range(3):
        s = [e.score for e in a.phase_entries(p)]
        assert s == sorted(s) and len(set(s)) == len(s) and s[-1] == best[p]
    assert [e.index for e in a.entries] == list(range(len(a.entries)))


def test_close_phase_names_the_phase_generalist_and_restarts_the_count():
    a = Archive()
    a.offer(entry(1.0))
    a.offer(entry(2.0))
    a.offer(None)
    part = a.close_phase(0, ["flat", "hills"], more=False)  # the run ends: the count stays as it was
    assert (part.phase, part.terrains, part.entry) == (0, ["flat", "hills"], 1)
    assert a.partitions == [part] and a.since_improvement == 1
    a.close_phase(0, ["rough"], more=True)
    assert a.since_improvement == 0


def test_the_counter_is_not_in_the_archive_files():
    a = Archive()
    a.offer(entry(1.0))
    a.offer(None)
    files = dict(archive_files(a, list(PARAM_NAMES)))
    doc = json.loads(files["archive.json"])
    assert "since_improvement" not in json.dumps(doc)
    with np.load(io.BytesIO(files["archive.npz"]), allow_pickle=False) as z:
        b = Archive.from_parts(doc, {k: z[k] for k in z.files})
    assert [e.score for e in b.entries] == [1.0] and b.since_improvement == 0
