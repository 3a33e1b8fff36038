"""Sweeps' ``--set`` grammar: values in TOML, nested keys, inline tables, a seed set in a copy
of its value."""

import pytest

from formation.scenarios.spec.errors import ScenarioError
from formation.scenarios.spec.load import parse_toml, read_scenario_text
from formation.scenarios.sweep import Axis, apply, parse_axis


def test_set_values_are_toml():
    assert parse_axis("sensing.noise_l=0,0.01, 5e-2") == Axis("sensing.noise_l", (0, 0.01, 0.05))
    axis = parse_axis("followers[1].gains=[1.0, 2.0],[3, 4]")
    assert axis.values == ([1.0, 2.0], [3, 4])
    assert parse_axis('name="a,b","c"').values == ("a,b", "c")
    for bad in ("sensing.noise_l", "=1", "x=1,,2", "x=[1"):
        with pytest.raises(ScenarioError):
            parse_axis(bad)


def test_apply_sets_nested_keys_and_refuses_missing_items():
    data = {"followers": [{"l": 1.0}, {"l": 2.0}], "robot": {"d": 0.1}}
    apply(data, "followers[1].l", 3.0)
    apply(data, "sensing.delay", 2)
    assert data["followers"][1]["l"] == 3.0 and data["sensing"] == {"delay": 2}
    with pytest.raises(ScenarioError, match="no item"):
        apply(data, "followers[5].l", 1.0)
    with pytest.raises(ScenarioError, match="no array"):
        apply(data, "obstacles[0].radius", 1.0)


def test_a_dotted_index_into_an_array_of_tables_says_how_to_write_it():
    from formation.scenarios.spec.errors import ScenarioError
    from formation.scenarios.sweep.grammar import apply

    data = {"followers": [{"name": "R2", "l": 1.0}]}
    with pytest.raises(ScenarioError, match=r"write name\[i\]"):
        apply(data, "followers.0.l", 0.8)
    apply(data, "followers[0].l", 0.8)
    assert data["followers"][0]["l"] == 0.8


def test_an_inline_table_is_one_value():
    """Its commas were taken for the values' (a TOML error before)."""
    axis = parse_axis("robot={d=0.1,radius=0.15},{d=0.2,radius=0.15}")
    assert axis.values == ({"d": 0.1, "radius": 0.15}, {"d": 0.2, "radius": 0.15})


def test_a_seed_is_set_in_a_copy_of_an_inline_table_value():
    """The seed went into the ``--set`` value itself, so its other rows showed it too."""
    from formation.scenarios.sweep.variants import Variant, variant_data

    text, source = read_scenario_text("lines_and_arcs")
    axis = parse_axis("sensing={noise_l=0.02}")
    data = variant_data(parse_toml(text, source), [axis], Variant(axis.values, seed=3))
    assert data["sensing"] == {"noise_l": 0.02, "seed": 3}
    assert axis.values == ({"noise_l": 0.02},)
