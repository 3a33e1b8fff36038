"""A follower's memory per configuration: the blocks its law and features keep, and the slots
it carries (the layout's prefix through its last block: an l-psi follower 2, with every feature
11; a trail follower all 48)."""

from collections.abc import Iterable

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
    """The slots ``config``'s memory carries: its kernels take and return this many."""
    return max(block.end for block in memory_blocks(config))


def memory_stride(chosen: Iterable[Config]) -> int:
    """The slots each follower of a formation of ``chosen`` configurations is given: the most
    any needs (0 for none); each configuration sized once (a formation repeats a few)."""
    return max((memory_size(config) for config in set(chosen)), default=0)


def memory_sizes() -> dict[Config, int]:
    """:func:`memory_size` of every configuration."""
    return {config: memory_size(config) for config in configs()}
