"""Sizes checked before any work: what a scenario asks of memory, and the bounds of the code."""

import os

from formation.scenarios.spec.errors import ScenarioError

MAX_STEPS = 5_000_000
"""The most RK4 steps of one rollout."""
MAX_ROBOTS = 20_000
MAX_DRAWN_ROBOTS = 2_000
"""The most robots the figures, the animation and the MCAP draw (beyond, they would take
minutes and gigabytes; a run of more robots is written with --no-plots)."""
MAX_REPLANS = 10_000
"""The most re-solves a replanning leader may ask for: each takes about 10 ms."""
DOUBLES_PER_ROBOT_STEP = 48
"""Doubles held per robot and sample: the closed loop's state and outputs, the trajectory's
arrays, the shape errors and the checks' working copies (measured: a 1001-robot run peaks at
about 40)."""
DOUBLES_PER_PAIR_STEP = 3
"""Doubles per robot pair and sample in the collision check's broad phase."""
NEIGHBOURS = 32
"""Pairs per robot the collision check's grid keeps for a large team (every pair up to
``control.collision.ALL_PAIRS_ROBOTS``)."""
USABLE_FRACTION = 0.8


def available_bytes() -> int:
    """Memory that can be had now (``MemAvailable``), else the machine's total."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def estimate_bytes(robots: int, steps: int, obstacles: int) -> int:
    """What a run of ``robots`` for ``steps`` among ``obstacles`` discs and walls needs."""
    samples = steps + 1
    pairs = min(robots * (robots - 1) // 2, robots * NEIGHBOURS) + robots * obstacles
    return 8 * samples * (robots * DOUBLES_PER_ROBOT_STEP + pairs * DOUBLES_PER_PAIR_STEP)


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB"


def check_size(source: str, robots: int, steps: int, obstacles: int) -> None:
    """Refuse (ScenarioError) a run beyond the code's bounds or the machine's memory."""
    if steps > MAX_STEPS:
        raise ScenarioError(
            source, "duration", f"{steps} steps of dt is more than the {MAX_STEPS} a run allows"
        )
    if robots > MAX_ROBOTS:
        raise ScenarioError(
            source, "followers", f"{robots} robots is more than the {MAX_ROBOTS} a run allows"
        )
    need = estimate_bytes(robots, steps, obstacles)
    have = available_bytes()
    if need > USABLE_FRACTION * have:
        raise ScenarioError(
            source,
            "duration",
            f"{robots} robots for {steps} steps need about {_gib(need)} of memory; "
            f"{_gib(have)} is available (shorten the duration, enlarge dt or drop robots)",
        )


def check_drawable(source: str, robots: int, what: str) -> None:
    """Refuse, before any work, to draw ``what`` of more than :data:`MAX_DRAWN_ROBOTS`."""
    if robots > MAX_DRAWN_ROBOTS:
        raise ScenarioError(
            source,
            "followers",
            f"{robots} robots is more than the {MAX_DRAWN_ROBOTS} {what} draw; give --no-plots "
            "(and no --animate or --mcap)",
        )
