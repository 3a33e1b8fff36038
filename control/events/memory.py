"""A follower's memory across the phases of a rollout: its :class:`Decision` slots as one phase
left them, carried into the next by follower name, so that a fault or a transition does not
silently restart the decisions of the followers it leaves alone.

A follower whose law and leaders are unchanged keeps every slot (its switching mode renumbered
to the same obstacle, should the obstacles be renumbered). One whose law or leaders change keeps
what still means something and starts the rest afresh:

- the applied command (what the acceleration limits move from) is always kept: it is the
  robot's, whatever law it runs;
- the leader-stop flag and timer are kept while its leaders are the same: they time those
  leaders' speed, and a new leader has not been seen slow for any time yet;
- the singular fallback's flag and side are kept while its law and leaders are the same: the
  flag names a leader slot (l–ψ on leader 1 or 2) and the side a sign of that pair's sin(γ1 −
  γ2);
- switching's mode is kept while the follower still switches and its obstacle is still there
  (the index renumbered to the same obstacle): the hysteresis is about the obstacle, not the
  law. The leader distance it holds is kept on the same leader and measured afresh, as at an
  entry, on a new one; the ramp after a switch back restarts (no ramp) on any change, since
  the new law's shape schedule already starts from the shape the follower has;
- the trail frame is kept only for an unchanged trail law: it is its leader's path, meaningless
  for another leader or an l–l law, and a transition ramps from the shape measured without it.
"""

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.shape import distance_np
from formation.control.engine.layout import FormationData
from formation.control.laws.follower import Config, Kind
from formation.control.laws.slots import NO_RAMP, Block, Decision
from formation.control.model.formation import Formation, Law
from formation.control.model.obstacles import Disc, Wall


def _slots(*blocks: Block) -> list[int]:
    """The slots of ``blocks``: carried by slot, since every configuration that keeps a block
    keeps it at the same place (the layout is a prefix, however many slots each carries)."""
    return [k for block in blocks for k in range(block.start, block.end)]


_SWITCHING = _slots(Block.SWITCHING, Block.RAMP)
_STOP = _slots(Block.STOP)
_FALLBACK = _slots(Block.FALLBACK)
_COMMAND = _slots(Block.APPLIED)
_FRAME = _slots(Block.FRAME)


@dataclass(frozen=True)
class Memory:
    """What one follower carried out of a phase: the ``law`` and ``config`` it ran, its
    ``decisions`` (its phase's memory slots,) at the phase's last sample, and the ``obstacles`` its
    switching mode numbers (mode j + 1: ``obstacles[j]``)."""

    law: Law
    config: Config
    decisions: NDArray[np.float64]
    obstacles: tuple[Disc | Wall, ...]


def remembered(
    formation: Formation,
    data: FormationData,
    decisions: NDArray[np.float64],
    obstacles: Sequence[Disc | Wall],
) -> dict[str, Memory]:
    """Each follower of ``formation`` (run as ``data`` among ``obstacles``) by name, with its
    row of ``decisions`` (F, ``data.memory``)."""
    return {
        f.name: Memory(f.law, data.configs[j], np.array(decisions[j]), tuple(obstacles))
        for j, f in enumerate(formation.followers)
    }


def _renumbered(mode: float, before: Sequence[Disc | Wall], after: Sequence[Disc | Wall]) -> float:
    """Switching's ``mode`` numbering ``before``'s obstacles as a mode numbering ``after``'s
    (0: its law); −1 when its obstacle is gone."""
    if not mode > 0.5:
        return 0.0
    obstacle = before[round(mode) - 1]
    same = [i for i, o in enumerate(after) if o is obstacle]
    return float(same[0] + 1) if same else -1.0


def carried(
    formation: Formation,
    data: FormationData,
    obstacles: Sequence[Disc | Wall],
    memory: Mapping[str, Memory],
    changed: Collection[str],
    poses: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The decisions (F, ``data.memory``) ``formation``'s followers start a phase with, run as
    ``data`` (its fresh decisions) among ``obstacles``, from the ``memory`` of the phase
    before; ``changed`` names the followers an event gave a law at this boundary, ``poses``
    (R, 3) are ``formation``'s robots now (see the module's notes)."""
    start = np.array(data.decisions, dtype=float)
    for j, f in enumerate(formation.followers):
        old = memory.get(f.name)
        if old is None:
            continue
        row, was, now = start[j], old.decisions, data.configs[j]
        same_leaders = old.law.leaders == f.law.leaders
        unchanged = same_leaders and old.law == f.law and f.name not in changed
        row[_COMMAND] = was[_COMMAND]
        if now.stop and old.config.stop and same_leaders:
            row[_STOP] = was[_STOP]
        if now.guard and old.config.guard and now.kind == old.config.kind and same_leaders:
            row[_FALLBACK] = was[_FALLBACK]
        if now.switch and old.config.switch:
            mode = _renumbered(float(was[Decision.MODE]), old.obstacles, obstacles)
            if mode >= 0:
                row[_SWITCHING] = was[_SWITCHING]
                row[Decision.MODE] = mode
                if not same_leaders:
                    lead = poses[formation.index(f.law.leaders[0])]
                    row[Decision.HELD] = float(distance_np(poses[j + 1], lead, formation.d))
                if not unchanged:
                    row[[Decision.OFFSET_A, Decision.OFFSET_B]] = 0.0
                    row[Decision.SINCE] = NO_RAMP
        if now.kind == Kind.TRAIL and old.config.kind == Kind.TRAIL and unchanged:
            row[_FRAME] = was[_FRAME]
    return start
