"""The law a robot runs at a sample: the codes of ``Trajectory.mode``."""

import enum


class Mode(enum.IntEnum):
    """What a robot runs: the lead robot's own motion, a follower's l–ψ or l–l law, l–l on a
    leader and an obstacle, a hold (its leader stopped), nothing (removed by a fault), or the
    trail law (l–ψ in a frame that follows the leader's path; codes kept as first written)."""

    LEADER = 0
    L_PSI = 1
    L_L = 2
    L_OBSTACLE = 3
    HOLD = 4
    REMOVED = 5
    TRAIL = 6

    @property
    def label(self) -> str:
        """The name used in files and figures: ``leader``, ``l-psi``, ``l-l``, ..."""
        return self.name.lower().replace("_", "-")

    @classmethod
    def from_label(cls, label: str) -> "Mode":
        return cls[label.upper().replace("-", "_")]


MODE_LABELS = tuple(m.label for m in Mode)
"""Labels in code order (``trajectory.npz`` writes them as ``mode_names``)."""
