"""One seed drives everything (``coevo.run.seeding``): children addressable as
``SeedSequence.spawn`` hands them out, distinct per component, and the ones the
algorithm uses where the docs say."""

from __future__ import annotations

import numpy as np
import pytest

from coevo.run.algorithm import Algorithm
from coevo.config import load_config
from coevo.run.seeding import EPISODES, EVALUATION, INIT, OPTIMIZER, SCHEDULE, VALIDATION, child_seed, int_seed, search_key

BASE = {"seed": 21, "budget": {"generations": 3}, "optimizer": {"kind": "snes", "popsize": 4},
        "training": {"terrains": ["flat", "hills:floor_height=2,scale=10", "rough:block_size=3,floor_height=0.2"],
                     "schedule": "random", "envs_per_generation": 2}}


def state(ss: np.random.SeedSequence) -> list[int]:
    return ss.generate_state(4).tolist()


def test_a_child_is_what_spawn_hands_out_at_that_key():
    root = np.random.SeedSequence(7)
    kids = np.random.SeedSequence(7).spawn(5)
    for k in range(5):
        assert state(child_seed(root, k)) == state(kids[k])
    grand = kids[EPISODES].spawn(13)[12]
    assert state(child_seed(root, EPISODES, 12)) == state(grand)


def test_a_child_does_not_depend_on_what_was_spawned_before():
    root = np.random.SeedSequence(7)
    before = state(child_seed(root, OPTIMIZER, 3))
    root.spawn(10)  # moves the spawn counter; an address does not use it
    assert state(child_seed(root, OPTIMIZER, 3)) == before


def test_components_generations_and_roots_get_distinct_seeds():
    root = np.random.SeedSequence(7)
    keys = [(c, i) for c in (INIT, OPTIMIZER, EPISODES, SCHEDULE, VALIDATION, EVALUATION) for i in range(20)]
    seeds = {int_seed(child_seed(root, *k)) for k in keys}
    assert len(seeds) == len(keys)
    assert int_seed(child_seed(np.random.SeedSequence(8), EPISODES, 0)) != int_seed(child_seed(root, EPISODES, 0))
    assert all(0 <= s < 2**32 for s in seeds)


def test_a_restart_has_seeds_of_its_own_and_a_first_search_keeps_the_phase_key():
    root = np.random.SeedSequence(7)
    assert search_key(3) == search_key(3, 0) == (3,)  # runs without restarts keep their seeds
    keys = [search_key(p, r) for p in range(4) for r in range(10)]
    seeds = {int_seed(child_seed(root, c, *k)) for c in (INIT, OPTIMIZER) for k in keys}
    assert len(seeds) == 2 * len(keys)


def test_the_algorithm_draws_its_seeds_at_the_documented_keys():
    algo = Algorithm(load_config(base=BASE))
    root = np.random.SeedSequence(21)
    val = algo.config.training.terrains
    assert list(algo.val_seed.values()) == [int_seed(child_seed(root, VALIDATION, k)) for k in range(len(val))]
    plan = algo.plan(6, 0)
    want = {int_seed(child_seed(root, EPISODES, 6)), int_seed(child_seed(root, EPISODES, 6, 1))}
    assert {job.seed for job in plan.train.jobs} == want  # generation 6's two environments
    g = algo.config.genome
    x0 = np.random.default_rng(child_seed(root, INIT, 0)).uniform(g.init_low, g.init_high, algo.n_genes)
    assert np.array_equal(np.asarray(Algorithm(load_config(base=BASE)).optimizer.mean), x0)


def test_the_same_seed_plans_the_same_generation_and_another_seed_does_not():
    a, b = Algorithm(load_config(base=BASE)), Algorithm(load_config(base=BASE))
    c = Algorithm(load_config(base={**BASE, "seed": 22}))
    pa, pb, pc = a.plan(0, 0), b.plan(0, 0), c.plan(0, 0)
    assert np.array_equal(pa.genomes, pb.genomes) and pa.envs == pb.envs
    assert [j.seed for j in pa.train.jobs] == [j.seed for j in pb.train.jobs]
    assert not np.array_equal(pa.genomes, pc.genomes)
    assert [j.seed for j in pa.train.jobs] != [j.seed for j in pc.train.jobs]


BODY = (1.5, 0.2, 1.5, 0.1934, 1.5, 0.08, 1.5, 0.2, 1.5, 0.1649, 1.5, 0.1728, 1.5, 0.08, 1.5, 0.2)


def test_a_body_start_sets_the_initial_body_and_keeps_the_weights_drawn():
    from coevo.body.controller import N_PARAMS

    plain = Algorithm(load_config(base=BASE))
    started = Algorithm(load_config(base={**BASE, "genome": {"body_start": list(BODY)}}))
    mean = np.asarray(started.optimizer.mean)
    assert np.array_equal(mean[:N_PARAMS], np.asarray(plain.optimizer.mean)[:N_PARAMS])
    assert np.allclose(started.encoder.decode(mean[None, N_PARAMS:])[0], BODY, rtol=0, atol=1e-12)
    assert not np.allclose(plain.encoder.decode(np.asarray(plain.optimizer.mean)[None, N_PARAMS:])[0], BODY)


@pytest.mark.parametrize("change, needle", [
    ({"genome": {"body_start": list(BODY[:15])}}, "body_start needs 16 values"),
    ({"genome": {"body_start": [2.0, *BODY[1:]]}}, "genome.body_start: outside the morphology bounds"),
    ({"genome": {"body_start": list(BODY)}, "encoder": {"kind": "cppn"}}, "encoder 'cppn' cannot start"),
    ({"genome": {"body_start": list(BODY)}, "encoder": {"kind": "fixed"}}, "encoder 'fixed' cannot start"),
])
def test_a_body_start_that_cannot_be_the_start_is_refused(change, needle):
    from coevo.config import ConfigError

    with pytest.raises(ConfigError, match=needle):
        load_config(base={**BASE, **change})
