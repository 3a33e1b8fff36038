"""The engine's stage kernels compute what the follower kernels compute, bit for bit, for every
configuration: given each pose's heading's cos and sin and the desired bearing's, without the
limits where none is set, and deciding from the same inputs."""

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from formation.control.engine import source
from formation.control.engine.kernels import KernelSet, free_of_limits, kernel_id, stage_id
from formation.control.engine.layout import formation_data
from formation.control.interface.header import interface_defines
from formation.control.interface.signals import FollowerOut, StageIn, StageOut
from formation.control.interface.sizes import memory_size
from formation.control.laws.follower import Config, Kind, configs
from formation.control.laws.slots import DECISIONS, NO_LIMIT, SWITCH_MEMORY, Block, Shared
from formation.control.model.formation import Follower, Formation, LPsiLaw

KERNELS = KernelSet()


def _shared(limits: bool) -> np.ndarray:
    keywords = {"v_max": 1.1, "w_max": 1.3, "v_min": -0.3, "a_max": 0.7, "alpha_max": 2.0}
    follower = Follower("B", LPsiLaw("A", 1.0, 2.5))
    formation = Formation("A", (follower,), 0.2, **(keywords if limits else {}))
    return np.array(formation_data(formation).shared)


Inputs = dict[str, Any]
"""A kernel's inputs by name."""


def _inputs(seed: int, shared: np.ndarray, memory: int) -> Inputs:
    rng = np.random.default_rng(seed)
    decisions = rng.uniform(-1.0, 1.0, memory)
    return {
        "pose": rng.uniform(-1, 1, 3),
        "leader": rng.uniform(-1, 1, 3) + np.array([1.0, 0.5, 0.0]),
        "velocity": rng.uniform(0.2, 1.0, 2),
        "second": rng.uniform(-1, 1, 3) + np.array([0.5, -1.0, 0.0]),
        "second_velocity": rng.uniform(0.2, 1.0, 2),
        "desired": np.array([1.0, 2.4, 0.1, -0.2]) + rng.uniform(-0.1, 0.1, 4),
        "gains": np.array([0.2, 1.5, 2.0]),
        "obstacle": np.array([0.5, -1.5, 0.4, 0.0, 0.0, 0.0]),
        "shared": shared,
        "decisions": decisions,
        "h": 0.01,
        "tau": float(rng.choice([0.005, 0.01])),
    }


def _trig(q: np.ndarray) -> list[float]:
    return [math.cos(q[2]), math.sin(q[2])]


def _stage_args(x: Inputs, tau: float) -> list[Any]:
    angle = x["desired"][1] + tau * x["desired"][3]
    return [
        x["pose"],
        _trig(x["pose"]),
        x["leader"],
        _trig(x["leader"]),
        x["velocity"],
        x["second"],
        _trig(x["second"]),
        x["second_velocity"],
        x["desired"],
        [math.cos(angle), math.sin(angle)],
        x["gains"],
        x["obstacle"],
        x["shared"],
        x["decisions"],
        x["h"],
        tau,
    ]


def _follower_args(x: Inputs, tau: float) -> list[Any]:
    names = ("pose", "leader", "velocity", "second", "second_velocity", "desired", "gains")
    return [*(x[n] for n in names), x["obstacle"], x["shared"], x["decisions"], x["h"], tau]


@pytest.mark.parametrize("limits", [True, False], ids=["limits", "no-limits"])
@pytest.mark.parametrize("index", range(len(configs())))
def test_stage_kernels_equal_the_follower_kernels(index: int, limits: bool) -> None:
    config = configs()[index]
    shared = _shared(limits)
    assert free_of_limits(shared) is not limits
    stage = KERNELS.stages[stage_id(config, free_of_limits(shared))]
    decider = KERNELS.deciders[stage_id(config, free_of_limits(shared))]
    for seed in range(4):
        x = _inputs(seed, shared, memory_size(config))
        tau = float(x["tau"])
        later = KERNELS.followers[kernel_id(config, False)](*_follower_args(x, tau))
        assert np.array_equal(np.asarray(stage(*_stage_args(x, tau))), np.asarray(later[0]))
        decided = KERNELS.followers[kernel_id(config, True)](*_follower_args(x, 0.0))
        direct = decider(*_stage_args(x, 0.0))
        for a, b in zip(direct, decided, strict=True):
            assert np.array_equal(np.asarray(a), np.asarray(b))


def test_any_limit_set_is_not_free() -> None:
    free = _shared(False)
    assert free_of_limits(free)
    for k, value in (
        (Shared.V_MAX, 2.0),
        (Shared.W_MAX, 2.0),
        (Shared.A_MAX, 1.0),
        (Shared.ALPHA_MAX, 1.0),
        (Shared.V_MIN, -1.0),
    ):
        one = free.copy()
        one[k] = value
        assert not free_of_limits(one), k.name
    assert free[Shared.V_MAX] == NO_LIMIT


def test_stage_kernels_are_named_and_sized_from_the_interface() -> None:
    index = configs().index(Config(Kind.TRAIL))  # its memory is the whole layout
    limited = stage_id(configs()[index], False)
    stage, decider = KERNELS.stages[limited], KERNELS.deciders[limited]
    for kernel in (stage, decider):
        assert kernel.name_in() == [p.label for p in StageIn]
        assert [kernel.size1_in(i) for i in range(kernel.n_in())] == [p.size for p in StageIn]
    assert stage.name_out() == [p.label for p in StageOut]
    assert decider.name_out() == [p.label for p in FollowerOut]
    assert [decider.size1_out(i) for i in range(decider.n_out())] == [p.size for p in FollowerOut]


def test_every_kernel_carries_its_configurations_own_memory() -> None:
    sizes = []
    for config in configs():
        size = memory_size(config)
        kernels = [KERNELS.followers[kernel_id(config, d)] for d in (False, True)]
        kernels += [KERNELS.stages[stage_id(config, f)] for f in (False, True)]
        kernels += [KERNELS.deciders[stage_id(config, f)] for f in (False, True)]
        for kernel in kernels:
            assert kernel.size1_in("decisions") == size, (config, kernel.name())
            if "decided" in kernel.name_out():
                assert kernel.size1_out("decided") == size, (config, kernel.name())
        sizes.append(size)
    # an l-psi follower's memory is its applied command alone; a trail follower's, everything
    assert min(sizes) == Block.APPLIED.size and max(sizes) == DECISIONS
    decide = KERNELS.decide
    assert decide.size1_in("decisions") == decide.size1_out("decided") == SWITCH_MEMORY
    assert decide.size1_in("frame") == Block.FRAME.size


def test_the_drivers_stage_tables_are_filled_by_the_interfaces_names() -> None:
    text = (Path(source.__file__).parent / "driver.c").read_text()
    # A table slot by number (t[2 + 3 * slot], arg[9]) would not follow a change of StageIn.
    assert not re.search(r"(?<![>.])\b(?:t|arg|res|o)\[\d", text)
    header = interface_defines(DECISIONS)
    for port in StageIn:
        assert f"FORMATION_STAGE_IN_{port.name} = {int(port)}" in header
        assert re.search(rf"\bFORMATION_STAGE_IN_{port.name}\b", text), port.name
    assert f"#define FORMATION_STAGE_ARGS {len(StageIn)}" in header
