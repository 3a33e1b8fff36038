"""The formation graph: who follows whom, as a networkx DiGraph, and its validation."""

from collections.abc import Sequence
from typing import Protocol

import networkx as nx


class FormationError(ValueError):
    """An invalid formation; ``follower`` names the robot at fault (None: the formation) and
    ``key`` the offending field."""

    def __init__(self, follower: str | None, key: str, message: str) -> None:
        self.follower = follower
        self.key = key
        self.message = message
        where = f"{follower}.{key}" if follower else key
        super().__init__(f"{where}: {message}")


class GraphLaw(Protocol):
    """What the graph reads of a follower's law."""

    @property
    def kind(self) -> str: ...

    @property
    def leaders(self) -> tuple[str, ...]: ...

    @property
    def desired(self) -> tuple[float, float]: ...


class Member(Protocol):
    """What the graph reads of a follower: its name and its law."""

    @property
    def name(self) -> str: ...

    @property
    def law(self) -> GraphLaw: ...


def formation_graph(leader: str, followers: Sequence[Member]) -> nx.DiGraph:
    """Build and validate the graph: unique names, known leaders, two distinct leaders for
    l–l, and no cycles (so every robot is driven, through its leaders, by the lead robot)."""
    graph = nx.DiGraph()
    graph.add_node(leader, root=True)
    for f in followers:
        if f.name in graph:
            raise FormationError(f.name, "name", f"robot name {f.name!r} is used twice")
        graph.add_node(f.name, root=False)
    for f in followers:
        leaders = f.law.leaders
        if len(set(leaders)) != len(leaders):
            raise FormationError(f.name, "leaders", f"the two leaders coincide ({leaders[0]!r})")
        for lead in leaders:
            if lead not in graph:
                raise FormationError(f.name, "leaders", f"unknown robot {lead!r}")
            if lead == f.name:
                raise FormationError(f.name, "leaders", "a robot cannot follow itself")
            graph.add_edge(lead, f.name, law=f.law.kind, desired=f.law.desired)
    try:
        cycle = nx.find_cycle(graph)
    except nx.NetworkXNoCycle:
        return graph
    path = " -> ".join([*(u for u, _ in cycle), cycle[0][0]])
    raise FormationError(cycle[-1][1], "leaders", f"the formation graph has a cycle: {path}")
