"""Property-based tests: the l–ψ shape errors decay at the gain rates for random shapes, gains
and initial errors, and random or mutated scenario files are accepted or refused in one line."""

import math
import tomllib
from importlib import resources

import numpy as np
from fixtures import key_paths, mutate, toml_dump
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from formation.control import Follower, Formation, LPsiLaw, SegmentMotion, Simulator
from formation.control.laws.lpsi import lpsi_shape
from formation.control.model.unicycle import wrap_angle_np
from formation.scenarios import builtin_names, loads_scenario
from formation.scenarios.spec.errors import ScenarioError

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(
    l_d=st.floats(0.5, 2.0),
    psi_d=st.floats(0.6, 2.9) | st.floats(-2.9, -0.6),
    alpha1=st.floats(0.5, 3.0),
    alpha2=st.floats(0.5, 3.0),
    e_l=st.floats(-0.2, 0.2),
    e_psi=st.floats(-0.3, 0.3),
    heading=st.floats(-0.4, 0.4),
    v=st.floats(0.2, 1.0),
    w=st.floats(-0.3, 0.3),
)
def test_lpsi_errors_decay_at_the_gain_rates(l_d, psi_d, alpha1, alpha2, e_l, e_psi, heading, v, w):
    # Eq. (3) makes l' = α1 (l_d − l) and ψ' = α2 (ψ_d − ψ) exactly, whatever the leader does,
    # while the law is defined (no actuator limits): e(t) = e(0) exp(−α t).
    d = 0.2
    l0, psi0 = l_d - e_l, psi_d - e_psi
    lead = np.zeros(3)
    bearing = psi0
    castor = l0 * np.array([math.cos(bearing), math.sin(bearing)])
    follower = np.array(
        [castor[0] - d * math.cos(heading), castor[1] - d * math.sin(heading), heading]
    )
    # Every example is a new formation: the compiled engine runs it with no compile.
    formation = Formation("L", (Follower("F", LPsiLaw("L", l_d, psi_d), (alpha1, alpha2)),), d)
    dt, steps = 0.005, 200
    motion = SegmentMotion.constant(v, w, dt * steps)
    trajectory = Simulator(formation, backend="c").run(motion, [lead, follower], dt, steps)
    final = trajectory.pose[-1].ravel()
    l, psi, _ = (float(x) for x in lpsi_shape(final[3:6], final[0:3], d))
    t = dt * steps
    assert abs((l_d - l) - e_l * math.exp(-alpha1 * t)) < 1e-7
    assert abs(float(wrap_angle_np(psi_d - psi)) - e_psi * math.exp(-alpha2 * t)) < 1e-7


BUILTIN_TEXT = {
    name: resources.files("formation.scenarios").joinpath(f"{name}.toml").read_text()
    for name in builtin_names()
}

values = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
    st.lists(st.floats(-3, 3), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@settings(max_examples=150, deadline=None)
@given(
    name=st.sampled_from(sorted(BUILTIN_TEXT)),
    pick=st.integers(0, 10_000),
    value=values,
    delete=st.booleans(),
)
def test_mutated_scenarios_are_accepted_or_refused_in_one_line(name, pick, value, delete):
    data = tomllib.loads(BUILTIN_TEXT[name])
    paths = key_paths(data)
    mutate(data, paths[pick % len(paths)], value, delete)
    text = toml_dump(data)
    try:
        loads_scenario(text, "mutated.toml")
    except ScenarioError as e:
        message = str(e)
        assert "\n" not in message
        assert message.startswith("mutated.toml")


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=200))
def test_random_text_is_refused_in_one_line(text):
    try:
        loads_scenario(text, "random.toml")
    except ScenarioError as e:
        assert "\n" not in str(e)
        assert str(e).startswith("random.toml")
