"""The numbers every follower shares (``shared[]``): each with its unit, its documented default,
the rule a valid value keeps and the feature that reads it (the step checks a threshold only
where the configuration uses it), and the orderings between them. The C API's checks and its
header's documentation are generated from this table."""

import enum

NO_LIMIT = 1e300
"""Stands for an absent actuator limit (finite, so the C needs no infinity)."""
MAX_MAGNITUDE = 1e6
"""The largest magnitude of a coordinate, angle, time or parameter a scenario or a measurement
may hold: a million metres, seconds or radians is beyond any formation, and larger values only
overflow the rollout."""


class Rule(enum.IntEnum):
    """What a valid value of a parameter is."""

    LIMIT = 0
    """> 0, or NO_LIMIT (none)."""
    REVERSE = 1
    """<= 0, or -NO_LIMIT (none)."""
    NON_NEGATIVE = 2
    POSITIVE = 3
    FLAG = 4
    """0 or 1."""
    FRACTION = 5
    """In (0, 1)."""


class Feature(enum.IntEnum):
    """What reads a parameter: checked only for a configuration that has the feature."""

    ALWAYS = 0
    SWITCHING = 1
    STOP = 2
    GUARD = 3


class Shared(enum.IntEnum):
    """The shared numbers, by index in ``shared[]``."""

    unit: str
    default: float
    rule: Rule
    feature: Feature
    doc: str

    def __new__(cls, unit: str, default: float, rule: Rule, feature: Feature, doc: str) -> "Shared":
        index = len(cls.__members__)
        member = int.__new__(cls, index)
        member._value_ = index
        member.unit, member.default, member.rule = unit, default, rule
        member.feature, member.doc = feature, doc
        return member

    V_MAX = "m/s", NO_LIMIT, Rule.LIMIT, Feature.ALWAYS, "forward speed limit"
    W_MAX = "rad/s", NO_LIMIT, Rule.LIMIT, Feature.ALWAYS, "turn-rate limit, both ways"
    ENTER = "m", 0.5, Rule.POSITIVE, Feature.SWITCHING, "the measure the obstacle law starts below"
    EXIT = "m", 0.7, Rule.POSITIVE, Feature.SWITCHING, "the measure the obstacle law ends above"
    STOP_SPEED = "m/s", 0.02, Rule.POSITIVE, Feature.STOP, "a leader slower than this is stopped"
    DWELL = "s", 0.5, Rule.POSITIVE, Feature.STOP, "how long it must stay that slow"
    SINGULAR_ENTER = (
        "1",
        0.05,
        Rule.FRACTION,
        Feature.GUARD,
        "|sin(gamma1 - gamma2)| below which l-psi takes over from l-l",
    )
    SINGULAR_EXIT = "1", 0.15, Rule.FRACTION, Feature.GUARD, "the value above which l-l resumes"
    CLEARANCE = "m", 0.8, Rule.POSITIVE, Feature.SWITCHING, "the clearance held from the obstacle"
    RAMP_RATE = "m/s", 1.0, Rule.POSITIVE, Feature.SWITCHING, "the peak rate of the ramp back"
    RAMP_MIN = "s", 1.0, Rule.POSITIVE, Feature.SWITCHING, "the shortest ramp back"
    RADIUS = "m", 0.0, Rule.NON_NEGATIVE, Feature.ALWAYS, "the robots' radius"
    BODY = "1", 0.0, Rule.FLAG, Feature.SWITCHING, "1: switching measures the body, 0: the castor"
    V_MIN = "m/s", -NO_LIMIT, Rule.REVERSE, Feature.ALWAYS, "reverse speed limit"
    A_MAX = "m/s^2", NO_LIMIT, Rule.LIMIT, Feature.ALWAYS, "acceleration limit"
    ALPHA_MAX = "rad/s^2", NO_LIMIT, Rule.LIMIT, Feature.ALWAYS, "angular acceleration limit"


SHARED = len(Shared)

ABOVE = (
    (Shared.EXIT, Shared.ENTER),
    (Shared.CLEARANCE, Shared.EXIT),
    (Shared.SINGULAR_EXIT, Shared.SINGULAR_ENTER),
)
"""Pairs ``(a, b)`` that must hold ``a > b`` (where both are read)."""


_RULE_TEXT = {
    Rule.LIMIT: "> 0 (FORMATION_NO_LIMIT: none)",
    Rule.REVERSE: "<= 0 (-FORMATION_NO_LIMIT: none)",
    Rule.NON_NEGATIVE: ">= 0",
    Rule.POSITIVE: "> 0",
    Rule.FLAG: "0 or 1",
    Rule.FRACTION: "in (0, 1)",
}


def _number(value: float) -> str:
    if abs(value) == NO_LIMIT:
        return ("-" if value < 0 else "") + "FORMATION_NO_LIMIT"
    return f"{value:g}"


def _ordering(member: Shared) -> str:
    above = [f", > {b.name}" for a, b in ABOVE if a is member]
    return "".join(above)


def describe(member: Shared) -> str:
    """``member``'s unit, rule, reader, meaning and default, as the C header documents it."""
    reader = "" if member.feature is Feature.ALWAYS else f"{member.feature.name.lower()}: "
    rule = _RULE_TEXT[member.rule] + _ordering(member)
    return f"{member.unit}, {rule}; {reader}{member.doc} (default {_number(member.default)})"


def defaults() -> list[float]:
    """Every parameter's default, in ``shared[]`` order."""
    return [s.default for s in Shared]


def valid(value: float, rule: Rule) -> bool:
    """Whether ``value`` keeps ``rule`` (the C API's check, for Python callers and tests)."""
    finite = abs(value) <= MAX_MAGNITUDE
    checks = {
        Rule.LIMIT: value == NO_LIMIT or (finite and value > 0),
        Rule.REVERSE: value == -NO_LIMIT or (finite and value <= 0),
        Rule.NON_NEGATIVE: finite and value >= 0,
        Rule.POSITIVE: finite and value > 0,
        Rule.FLAG: value in (0.0, 1.0),
        Rule.FRACTION: 0 < value < 1,
    }
    return checks[rule]
