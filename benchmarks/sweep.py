"""A 64-variant sweep, one variant a task against the batches ``formation sweep`` sends, in one
run: the same sweep (lines_and_arcs over two follower distances, sensing noise and two seeds)
on a fresh local Dask cluster each time. Prints JSON."""

import argparse
import json
import time
from typing import Any

from formation.scenarios.spec.load import parse_toml, read_scenario_text
from formation.scenarios.sweep import plan_sweep
from formation.scenarios.sweep.grammar import parse_axis
from formation.scenarios.sweep.runner import Status, batch_size, execute

SETS = (
    "followers[0].l=0.8,1.0,1.2,1.4",
    "followers[1].l=0.8,1.0,1.2,1.4",
    "sensing.noise_l=0,0.01",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    text, source = read_scenario_text("lines_and_arcs")
    sweep = plan_sweep(parse_toml(text, source), source, [parse_axis(s) for s in SETS], seeds=2)
    rows: list[dict[str, Any]] = []
    for batch in (1, None):
        t0 = time.perf_counter()
        outcomes = execute(sweep, workers=args.workers, batch=batch)
        seconds = time.perf_counter() - t0
        assert all(o.status is Status.OK for o in outcomes)
        size = batch or batch_size(len(sweep.variants), args.workers)
        rows.append({"variants_per_task": size, "tasks": -(-len(outcomes) // size), "s": seconds})
    print(
        json.dumps(
            {
                "variants": len(sweep.variants),
                "workers": args.workers,
                "rows": rows,
                "speedup": rows[0]["s"] / rows[1]["s"],
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
