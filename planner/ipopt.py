"""Ipopt's options, built in one place for every NLP the planner solves."""

from typing import Any

MAX_ITERATIONS = 1000


def ipopt_options(
    verbose: bool = False, *, warm: bool = False, time_limit: float | None = None
) -> dict[str, Any]:
    """``nlpsol`` options: Ipopt quiet unless ``verbose``; ``warm`` starts from a previous
    primal-dual solution; ``time_limit`` (s) stops Ipopt's wall clock."""
    ipopt: dict[str, Any] = {
        "print_level": 5 if verbose else 0,
        "sb": "yes",
        "max_iter": MAX_ITERATIONS,
    }
    if warm:
        ipopt |= {
            "warm_start_init_point": "yes",
            "warm_start_bound_push": 1e-9,
            "warm_start_bound_frac": 1e-9,
            "warm_start_slack_bound_push": 1e-9,
            "warm_start_mult_bound_push": 1e-9,
            "mu_init": 1e-5,
        }
    if time_limit is not None:
        ipopt["max_wall_time"] = time_limit
    return {"ipopt": ipopt, "print_time": verbose}
