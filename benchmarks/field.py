"""What the height-field grid costs: memory of one worker that has met the whole
49-environment train suite, and the time to build a body on a height field.

    python benchmarks/field.py [--bodies 20]

In this one process (as a worker of the batch backend would): generate every
terrain of the train suite (``make_terrain``) and build one body on each
(``physics.build``, which caches each terrain's height-field spec), printing the
resident memory (psutil) before and after; then build ``--bodies`` new random
bodies on a rough and a hills field and print the median build time per body
and terrain. Run it on two versions of ``coevo/terrains/common.py`` to compare
grids. Not a test; well under a minute.
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np
import psutil


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies", type=int, default=20)
    args = ap.parse_args()
    from coevo.body import morphology as M
    from coevo.body import physics
    from coevo.terrains import get_suite, make_terrain
    from coevo.terrains.common import NCOL, NROW, SIZE_X, SIZE_Y

    proc = psutil.Process()
    physics.build(None, "flat")  # imports, parsed ant.xml
    gc.collect()
    before = proc.memory_info().rss / 2**20
    suite = list(get_suite("train"))
    for spec in suite:
        physics.build(None, make_terrain(spec))
    gc.collect()
    after = proc.memory_info().rss / 2**20
    rng = np.random.default_rng(0)
    times: dict[str, list[float]] = {}
    for spec in ("rough:block_size=2,floor_height=0.4", "hills:scale=10,floor_height=2.4"):
        terrain = make_terrain(spec)
        for _ in range(args.bodies):
            body = M.DEFAULT_BOUNDS.sample(rng)
            t0 = time.perf_counter()
            physics.build(body, terrain)
            times.setdefault(spec.split(":")[0], []).append(time.perf_counter() - t0)
    print(f"grid {NROW} x {NCOL} points, half extents {SIZE_X:g} x {SIZE_Y:g} m")
    print(f"resident memory: {before:.0f} MiB -> {after:.0f} MiB after the {len(suite)} train-suite terrains "
          f"(+{after - before:.0f} MiB)")
    for kind, t in times.items():
        print(f"build a new body on {kind}: median {1e3 * np.median(t):.1f} ms ({len(t)} bodies)")


if __name__ == "__main__":
    main()
