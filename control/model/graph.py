"""The formation graph: who follows whom, its validation and the order leaders come first in
(plain Python: networkx, a fifth of a second to import, only for the DiGraph itself)."""

import heapq
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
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


def _successors(leader: str, followers: Sequence[Member]) -> dict[str, list[str]]:
    """Each robot's followers, robots and edges in the order given; FormationError for a
    name used twice, a leader unknown, twice or the follower itself."""
    successors: dict[str, list[str]] = {leader: []}
    for f in followers:
        if f.name in successors:
            raise FormationError(f.name, "name", f"robot name {f.name!r} is used twice")
        successors[f.name] = []
    for f in followers:
        leaders = f.law.leaders
        if len(set(leaders)) != len(leaders):
            raise FormationError(f.name, "leaders", f"the two leaders coincide ({leaders[0]!r})")
        for lead in leaders:
            if lead not in successors:
                raise FormationError(f.name, "leaders", f"unknown robot {lead!r}")
            if lead == f.name:
                raise FormationError(f.name, "leaders", "a robot cannot follow itself")
            successors[lead].append(f.name)
    return successors


def _cycle(successors: dict[str, list[str]]) -> list[str] | None:
    """The first cycle a depth-first search in the robots' order meets, as its robots with
    the first repeated at the end; None if there is none."""
    done: set[str] = set()
    for start in successors:
        if start in done:
            continue
        path, branches, on_path = [start], [iter(successors[start])], {start}
        while branches:
            step = next(branches[-1], None)
            if step is None:
                branches.pop()
                on_path.discard(path[-1])
                done.add(path.pop())
            elif step in on_path:
                return [*path[path.index(step) :], step]
            elif step not in done:
                path.append(step)
                on_path.add(step)
                branches.append(iter(successors[step]))
    return None


def check_graph(leader: str, followers: Sequence[Member]) -> dict[str, list[str]]:
    """Validate the graph: unique names, known leaders, two distinct leaders for l–l, and no
    cycles (so every robot is driven, through its leaders, by the lead robot); each robot's
    followers."""
    successors = _successors(leader, followers)
    cycle = _cycle(successors)
    if cycle is not None:
        path = " -> ".join(cycle)
        raise FormationError(cycle[0], "leaders", f"the formation graph has a cycle: {path}")
    return successors


def leaders_first(leader: str, followers: Sequence[Member]) -> tuple[int, ...]:
    """Follower indices in an order where leaders come first, the earliest given first among
    those ready (networkx's lexicographical topological sort by index)."""
    successors = check_graph(leader, followers)
    index = {f.name: i for i, f in enumerate(followers)}
    waiting = {f.name: len(f.law.leaders) for f in followers}
    ready, order = [(-1, leader)], []
    while ready:
        _, name = heapq.heappop(ready)
        if name in index:
            order.append(index[name])
        for follower in successors[name]:
            waiting[follower] -= 1
            if waiting[follower] == 0:
                heapq.heappush(ready, (index[follower], follower))
    return tuple(order)


def formation_graph(leader: str, followers: Sequence[Member]) -> "nx.DiGraph":
    """The validated graph (:func:`check_graph`), leader → follower edges labelled with ``law``
    and ``desired`` shape variables."""
    import networkx as nx

    check_graph(leader, followers)
    graph = nx.DiGraph()
    graph.add_node(leader, root=True)
    for f in followers:
        graph.add_node(f.name, root=False)
    for f in followers:
        for lead in f.law.leaders:
            graph.add_edge(lead, f.name, law=f.law.kind, desired=f.law.desired)
    return graph
