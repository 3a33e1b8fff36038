"""A follower's memory per configuration: the blocks its law and features keep, and how many
slots they are (an l-psi follower with every feature keeps 11; a trail follower all 48)."""

from formation.control.interface.memory import Block
from formation.control.laws.follower import Config, Kind, configs


def memory_blocks(config: Config) -> tuple[Block, ...]:
    """The memory blocks ``config`` reads or writes, in layout order."""
    kept = {
        Block.SWITCHING: config.switch,
        Block.STOP: config.stop,
        Block.FALLBACK: config.guard,
        Block.RAMP: config.switch,
        Block.APPLIED: True,
        Block.FRAME: config.kind == Kind.TRAIL,
    }
    return tuple(block for block in Block if kept[block])


def memory_size(config: Config) -> int:
    """The slots ``config``'s memory needs."""
    return sum(block.size for block in memory_blocks(config))


def memory_sizes() -> dict[Config, int]:
    """:func:`memory_size` of every configuration."""
    return {config: memory_size(config) for config in configs()}
