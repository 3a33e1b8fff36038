"""A follower's memory, held over a step: named slots in named blocks, one block per law or
feature. The layout is the slots in declaration order, each block contiguous; a configuration
uses only its blocks (:func:`formation.control.interface.sizes.memory_blocks`) and carries the
layout's prefix up to the end of its last one (:func:`~.sizes.memory_size`): the applied command
every configuration keeps comes first, then the stop hold, the fallback, switching, and the
trail frame last."""

import enum

TRAIL_LINKS = 32
"""The links of a trail follower's frame (:mod:`formation.control.laws.trail`)."""
NO_RAMP = 1e9
"""``SINCE`` of a follower that has not switched: its ramp long over."""
NO_COMMAND = 1e9
"""``APPLIED_V`` and ``APPLIED_W`` before the first command: nothing to limit a change from."""


class Check(enum.IntEnum):
    """How the exported step checks a slot's value (``FORMATION_CHECK_*``) against its
    :class:`Domain`'s bounds."""

    ANY = 0
    """Any number the memory's generic bound holds (its finiteness and magnitude)."""
    WHOLE = 1
    """A whole number from ``low`` to ``high``."""
    RANGE = 2
    """From ``low`` to ``high``."""
    REACH = 3
    """From ``low`` to ``high`` plus the follower's castor offset ``d``."""
    COMMAND = 4
    """NO_COMMAND, or at most ``high`` in magnitude."""


class Bound(enum.Enum):
    """A bound the exported header names (``FORMATION_<name>``), where a domain's is not a
    number written here."""

    MAX_OBSTACLES = "the most obstacles a step takes"
    MAX_DISTANCE = "m: the farthest a leader may be"
    MAX_SPEED = "m/s: the fastest command"
    MAX_TURN_RATE = "rad/s: the fastest turn"
    MAX_MEMORY = "the largest magnitude of a slot"


class Domain(enum.Enum):
    """The values a slot the controller itself writes can hold: any other is a corrupted state,
    which the exported step refuses (``FORMATION_ERROR_STATE``)."""

    check: Check
    low: float | Bound
    high: float | Bound

    def __new__(cls, check: Check, low: float | Bound, high: float | Bound) -> "Domain":
        member = object.__new__(cls)
        member._value_ = len(cls.__members__)
        member.check, member.low, member.high = check, low, high
        return member

    ANY = Check.ANY, 0.0, 0.0
    FLAG = Check.WHOLE, 0.0, 1.0
    LEADER = Check.WHOLE, 0.0, 2.0
    """0, or the leader (1 or 2) the l-l fallback follows."""
    SIGN = Check.WHOLE, -1.0, 1.0
    MODE = Check.WHOLE, 0.0, Bound.MAX_OBSTACLES
    TIME = Check.RANGE, 0.0, Bound.MAX_MEMORY
    """s, from 0 (NO_RAMP is a time too: a ramp long over)."""
    DISTANCE = Check.REACH, 0.0, Bound.MAX_DISTANCE
    """m: a castor's distance to a leader at most MAX_DISTANCE from the follower."""
    SPEED = Check.COMMAND, 0.0, Bound.MAX_SPEED
    TURN_RATE = Check.COMMAND, 0.0, Bound.MAX_TURN_RATE


class Block(enum.Enum):
    """A block of memory, by what keeps it."""

    APPLIED = "the acceleration limits: the command last applied"
    STOP = "the slow-leader stop hold"
    FALLBACK = "the l-l singular fallback"
    SWITCHING = "obstacle switching: the obstacle followed and the distance held"
    RAMP = "obstacle switching: the ramp back to the shape"
    FRAME = "the trail law's frame"

    @property
    def slots(self) -> tuple["Decision", ...]:
        return tuple(s for s in Decision if s.block is self)

    @property
    def start(self) -> int:
        return int(self.slots[0])

    @property
    def size(self) -> int:
        return sum(s.width for s in self.slots)

    @property
    def end(self) -> int:
        """The slot after its last: the memory a configuration whose last block it is carries."""
        return self.start + self.size


class Decision(enum.IntEnum):
    """A follower's memory slots, by index in the full layout (``LINKS`` starts a run of
    :data:`TRAIL_LINKS`: the headings of a trail frame's links at the step's end, rad)."""

    block: Block
    domain: Domain
    doc: str
    width: int

    def __new__(cls, block: Block, domain: Domain, doc: str, width: int = 1) -> "Decision":
        start = sum(m.width for m in cls.__members__.values())
        slot = int.__new__(cls, start)
        slot._value_ = start
        slot.block, slot.domain, slot.doc, slot.width = block, domain, doc, width
        return slot

    APPLIED_V = Block.APPLIED, Domain.SPEED, "m/s: the speed last applied (NO_COMMAND: none yet)"
    APPLIED_W = (
        Block.APPLIED,
        Domain.TURN_RATE,
        "rad/s: the turn rate last applied (NO_COMMAND: none yet)",
    )
    STOP = Block.STOP, Domain.FLAG, "1 while the stop hold holds"
    TIMER = Block.STOP, Domain.TIME, "s: how long the leader has been slower than STOP_SPEED"
    FLAG = Block.FALLBACK, Domain.LEADER, "0, or l-psi on leader 1 or 2 near l-l's singularity"
    SIDE = Block.FALLBACK, Domain.SIGN, "the side the fallback keeps"
    MODE = (
        Block.SWITCHING,
        Domain.MODE,
        "0: the follower's own law; j + 1: the obstacle law on obstacle j",
    )
    HELD = Block.SWITCHING, Domain.DISTANCE, "m: the leader distance held under the obstacle law"
    OFFSET_A = Block.RAMP, Domain.ANY, "the offset of a (l) the ramp back starts from"
    OFFSET_B = Block.RAMP, Domain.ANY, "the offset of b (psi) the ramp back starts from"
    SINCE = Block.RAMP, Domain.TIME, "s: the time since the switch back (NO_RAMP: none)"
    FRAME = Block.FRAME, Domain.ANY, "rad: the trail frame's heading at the step's start"
    FRAME_RATE = Block.FRAME, Domain.ANY, "rad/s: its rate over the step"
    FRAME_SET = (
        Block.FRAME,
        Domain.FLAG,
        "1 once set (at the first decision, to the leader's heading)",
    )
    TAIL = Block.FRAME, Domain.ANY, "rad: the last link's heading at the step's start"
    TAIL_RATE = Block.FRAME, Domain.ANY, "rad/s: its rate over the step"
    LINKS = Block.FRAME, Domain.ANY, "rad: the links' headings at the step's end", TRAIL_LINKS


DECISIONS = sum(s.width for s in Decision)
"""The full layout's slots (a trail follower uses them all)."""
SWITCH_MEMORY = Block.RAMP.end
"""The prefix switching's decision reads and writes (its blocks and those before them)."""


def _check_layout() -> None:
    order = [s.block for s in Decision]
    for block in Block:
        first, last = order.index(block), len(order) - order[::-1].index(block)
        if any(b is not block for b in order[first:last]):
            raise TypeError(f"memory block {block.name} is not contiguous")
    if Block.FRAME.start != SWITCH_MEMORY or Block.FRAME.end != DECISIONS:
        raise TypeError("the trail frame must follow switching's blocks, last")


_check_layout()
