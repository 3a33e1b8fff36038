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
    doc: str
    width: int

    def __new__(cls, block: Block, doc: str, width: int = 1) -> "Decision":
        start = sum(m.width for m in cls.__members__.values())
        slot = int.__new__(cls, start)
        slot._value_ = start
        slot.block, slot.doc, slot.width = block, doc, width
        return slot

    APPLIED_V = Block.APPLIED, "m/s: the speed last applied (NO_COMMAND: none yet)"
    APPLIED_W = Block.APPLIED, "rad/s: the turn rate last applied (NO_COMMAND: none yet)"
    STOP = Block.STOP, "1 while the stop hold holds"
    TIMER = Block.STOP, "s: how long the leader has been slower than STOP_SPEED"
    FLAG = Block.FALLBACK, "0, or l-psi on leader 1 or 2 near l-l's singularity"
    SIDE = Block.FALLBACK, "the side the fallback keeps"
    MODE = Block.SWITCHING, "0: the follower's own law; j + 1: the obstacle law on obstacle j"
    HELD = Block.SWITCHING, "m: the leader distance held under the obstacle law"
    OFFSET_A = Block.RAMP, "the offset of a (l) the ramp back starts from"
    OFFSET_B = Block.RAMP, "the offset of b (psi) the ramp back starts from"
    SINCE = Block.RAMP, "s: the time since the switch back (NO_RAMP: none)"
    FRAME = Block.FRAME, "rad: the trail frame's heading at the step's start"
    FRAME_RATE = Block.FRAME, "rad/s: its rate over the step"
    FRAME_SET = Block.FRAME, "1 once set (at the first decision, to the leader's heading)"
    TAIL = Block.FRAME, "rad: the last link's heading at the step's start"
    TAIL_RATE = Block.FRAME, "rad/s: its rate over the step"
    LINKS = Block.FRAME, "rad: the links' headings at the step's end", TRAIL_LINKS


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
