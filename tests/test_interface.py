"""The controller's interface is declared once (formation.control.interface): the laws' slots,
the kernels' inputs and outputs and the memory's blocks are views of it."""

import re
from importlib import resources

import pytest

from formation.control.engine.kernels import KernelSet
from formation.control.interface.filtering import ClearanceIn, ClearanceOut, FilterIn, FilterOut
from formation.control.interface.memory import DECISIONS, TRAIL_LINKS, Block, Decision
from formation.control.interface.parameters import (
    ABOVE,
    MAX_MAGNITUDE,
    NO_LIMIT,
    Rule,
    Shared,
    defaults,
    valid,
)
from formation.control.interface.signals import (
    DecideIn,
    DecideOut,
    EstimateIn,
    EstimateOut,
    FollowerIn,
    FollowerOut,
    MeasureIn,
    MeasureOut,
    SenseIn,
    SenseOut,
)
from formation.control.interface.sizes import memory_blocks, memory_size
from formation.control.laws import slots
from formation.control.laws.follower import Config, Kind, configs


def test_the_memory_is_its_blocks_laid_end_to_end():
    starts = [b.start for b in Block]
    assert starts == sorted(starts) and starts[0] == 0
    for before, after in zip(Block, list(Block)[1:], strict=False):
        assert before.start + before.size == after.start
    assert sum(b.size for b in Block) == DECISIONS == Decision.LINKS + TRAIL_LINKS
    assert Block.FRAME.slots[-1] is Decision.LINKS


def test_a_configuration_keeps_only_the_memory_of_its_law_and_features():
    full = Config(Kind.L_PSI, switch=True, stop=True, guard=True)
    assert memory_size(full) == 11
    assert memory_blocks(Config(Kind.L_PSI)) == (Block.APPLIED,)
    # The layout is a prefix: each carries the slots up to its last block's end.
    assert memory_size(Config(Kind.L_PSI)) == Block.APPLIED.size == 2
    assert memory_size(Config(Kind.L_L, guard=True)) == Block.FALLBACK.end
    assert memory_size(Config(Kind.TRAIL, switch=True, stop=True, guard=True)) == DECISIONS
    assert max(memory_size(c) for c in configs() if c.kind != Kind.TRAIL) == 11
    # The blocks a non-trail configuration keeps all precede the trail frame.
    assert all(Block.FRAME not in memory_blocks(c) for c in configs() if c.kind != Kind.TRAIL)


def test_the_laws_slots_are_the_interfaces():
    assert slots.Decision is Decision and slots.Shared is Shared
    assert slots.DECISIONS == DECISIONS


def test_every_kernel_input_and_output_is_named_and_sized_from_the_interface():
    kernel = KernelSet().followers[-1]  # a trail follower's: its memory is the whole layout
    assert kernel.name_in() == [p.label for p in FollowerIn]
    assert kernel.name_out() == [p.label for p in FollowerOut]
    assert [kernel.size1_in(i) for i in range(kernel.n_in())] == [p.size for p in FollowerIn]
    assert [kernel.size1_out(i) for i in range(kernel.n_out())] == [p.size for p in FollowerOut]


def test_the_documented_defaults_keep_every_rule_and_ordering():
    values = defaults()
    assert all(valid(values[s], s.rule) for s in Shared)
    assert all(values[a] > values[b] for a, b in ABOVE)


@pytest.mark.parametrize(
    ("value", "rule", "ok"),
    [
        (NO_LIMIT, Rule.LIMIT, True),
        (-NO_LIMIT, Rule.LIMIT, False),
        (float("inf"), Rule.LIMIT, False),
        (0.0, Rule.LIMIT, False),
        (-NO_LIMIT, Rule.REVERSE, True),
        (float("nan"), Rule.REVERSE, False),
        (2 * MAX_MAGNITUDE, Rule.POSITIVE, False),
        (0.5, Rule.FLAG, False),
        (1.0, Rule.FRACTION, False),
    ],
)
def test_a_rule_refuses_what_it_should(value, rule, ok):
    assert valid(value, rule) is ok


def test_a_scenario_and_the_exported_step_share_one_bound():
    from formation.control.engine import export
    from formation.scenarios.spec import reader

    assert reader.MAX_MAGNITUDE == export.MAX_COORDINATE == MAX_MAGNITUDE


def test_the_drivers_leader_slots_are_one_pose_and_velocity_apart():
    # driver.c fills FORMATION_IN_LEADER + 2 * slot and FORMATION_IN_VELOCITY + 2 * slot.
    assert FollowerIn.SECOND_LEADER == FollowerIn.LEADER + 2
    assert FollowerIn.SECOND_VELOCITY == FollowerIn.VELOCITY + 2


def test_the_engines_key_holds_every_template_its_units_are_rendered_from(monkeypatch):
    from formation.control.engine import source, template

    read: list[str] = []
    original = template.template_text

    def spy(name: str) -> str:
        read.append(name)
        return original(name)

    monkeypatch.setattr(template, "template_text", spy)
    source.driver_unit(KernelSet())
    source.generated_kernels(KernelSet())
    assert set(read) == set(source.ENGINE_TEMPLATES)


def test_every_kernel_names_its_inputs_and_outputs():
    for f in KernelSet().all():
        names = [*f.name_in(), *f.name_out()]
        assert not any(n.startswith(("i", "o")) and n[1:].isdigit() for n in names), f.name()


@pytest.mark.parametrize(
    "which, ins, outs",
    [
        ("filter", FilterIn, FilterOut),
        ("clearance", ClearanceIn, ClearanceOut),
        ("measure", MeasureIn, MeasureOut),
        ("decide", DecideIn, DecideOut),
        ("sense", SenseIn, SenseOut),
        ("estimate", EstimateIn, EstimateOut),
    ],
)
def test_the_controllers_other_kernels_are_named_and_sized_from_the_interface(which, ins, outs):
    kernel = getattr(KernelSet(), which)
    assert kernel.name_in() == [p.label for p in ins]
    assert kernel.name_out() == [p.label for p in outs]
    assert [kernel.numel_in(i) for i in range(kernel.n_in())] == [p.size for p in ins]
    assert [kernel.numel_out(i) for i in range(kernel.n_out())] == [p.size for p in outs]


def test_the_controller_names_every_kernel_argument_it_passes():
    engine = resources.files("formation.control.engine")
    for name in ("controller.c", "driver.c"):
        assert re.findall(r"\b(?:arg|res)\[\d+\]", engine.joinpath(name).read_text()) == []
    text = engine.joinpath("controller.c").read_text()
    assert "FORMATION_FILTER_IN_PARAMS" in text and "FORMATION_CLEARANCE_OUT_GAP" in text


def test_a_formation_that_sets_no_number_shares_the_documented_defaults(monkeypatch):
    from formation.control import Follower, Formation, LPsiLaw
    from formation.control.engine.layout import shared_values
    from formation.control.engine.settings import LoopSettings
    from formation.control.laws.safety import Safety

    pair = Formation("R1", (Follower("R2", LPsiLaw("R1", 1.0, 2.4)),), d=0.1)
    assert list(shared_values(pair, LoopSettings())) == defaults()
    assert Safety().values() == defaults()[Shared.STOP_SPEED : Shared.SINGULAR_EXIT + 1]
    monkeypatch.setattr(Shared.RAMP_RATE, "default", 2.5)
    assert shared_values(pair, LoopSettings())[Shared.RAMP_RATE] == 2.5
    limited = Formation("R1", pair.followers, d=0.1, v_max=1.2)
    assert shared_values(limited, LoopSettings())[Shared.V_MIN] == -1.2
