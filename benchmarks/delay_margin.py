"""The delay margin of the l–ψ law: the longest sensing delay (s) at which a follower straight
behind its leader still recovers from a 0.05 rad heading error, by bisection on the delay in
steps of dt = 0.01 s, for a base case and with one parameter changed at a time. For comparison,
the distance loop alone (e' = −α1 e(t − τ)) is stable up to τ = π / (2 α1), and
``formation.control.analysis.delay.delay_margins`` predicts it from the sampled loop's spectral
radius. Prints JSON; ``--out FILE`` also writes it (``benchmarks/results/delay_margin.json``)."""

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from results_file import report

from formation.control import Follower, Formation, LoopSettings, LPsiLaw, SegmentMotion, Simulator
from formation.control.analysis.delay import delay_margins
from formation.control.laws.sensing import Sensing

DT, SECONDS = 0.01, 60.0
BASE = {"d": 0.2, "alpha1": 2.0, "alpha2": 2.0, "v_leader": 0.5, "l": 1.0}


def formation_of(case: dict[str, float]) -> Formation:
    return Formation(
        "L",
        (Follower("F", LPsiLaw("L", case["l"], math.pi), (case["alpha1"], case["alpha2"])),),
        case["d"],
    )


def recovers(case: dict[str, float], steps: int) -> bool:
    formation = formation_of(case)
    start = np.array([[0.0, 0.0, 0.0], [-case["l"] - 0.1 - case["d"], 0.0, 0.05]])
    motion = SegmentMotion.constant(case["v_leader"], 0.0, SECONDS)
    simulator = Simulator(formation, LoopSettings(sensing=Sensing(delay=steps)))
    heading = np.abs(simulator.run(motion, start, DT, round(SECONDS / DT)).pose[:, 1, 2])
    window = round(10.0 / DT)
    return bool(np.isfinite(heading).all() and heading[-window:].max() < heading[:window].max())


def margin(case: dict[str, float]) -> float:
    stable, unstable = 0, 200
    while unstable - stable > 1:
        middle = (stable + unstable) // 2
        stable, unstable = (middle, unstable) if recovers(case, middle) else (stable, middle)
    return stable * DT


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    rows = []
    cases: list[tuple[str | None, float]] = [
        (None, 0.0),
        ("d", 0.4),
        ("alpha1", 1.0),
        ("alpha2", 1.0),
        ("v_leader", 1.0),
        ("l", 2.0),
    ]
    for key, value in cases:
        case = dict(BASE)
        if key is not None:
            case[key] = value
        predicted = float(delay_margins(formation_of(case), case["v_leader"], period=DT)[0])
        rows.append(
            {
                **case,
                "margin_s": margin(case),
                "analysis_s": predicted,
                "distance_loop_s": math.pi / (2 * case["alpha1"]),
            }
        )
        print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    report({"dt": DT, "rows": rows}, args.out)


if __name__ == "__main__":
    main()
