"""The formation graph's checks and order without networkx: the same order, the same cycle and
the same errors as networkx gives, on random graphs."""

import networkx as nx
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation.control.model.formation import Follower, Formation, LLaw, LPsiLaw
from formation.control.model.graph import FormationError, check_graph, leaders_first


def _followers(leads: list[list[int]]) -> list[Follower]:
    """Followers R1..Rn (R0 the leader), follower i led by the robots ``leads[i]``."""
    followers = []
    for i, lead in enumerate(leads, start=1):
        names = tuple(f"R{j}" for j in lead)
        law = LPsiLaw(names[0], 1.0, 2.0) if len(names) == 1 else LLaw(names, (1.0, 1.0))
        followers.append(Follower(f"R{i}", law))
    return followers


def _networkx(followers: list[Follower]) -> nx.DiGraph:
    graph = nx.DiGraph()
    graph.add_node("R0")
    graph.add_nodes_from(f.name for f in followers)
    for f in followers:
        graph.add_edges_from((lead, f.name) for lead in f.law.leaders)
    return graph


LEADS = st.integers(1, 9).flatmap(
    lambda n: st.lists(
        st.lists(st.integers(0, n - 1), min_size=1, max_size=2, unique=True),
        min_size=n,
        max_size=n,
    )
)
"""Each follower's leaders among the other robots (a draw j at or past its own index i is
robot j + 1)."""


@settings(max_examples=300, deadline=None)
@given(LEADS)
def test_order_and_cycles_agree_with_networkx(leads):
    followers = _followers([[j + (j >= i) for j in lead] for i, lead in enumerate(leads, 1)])
    graph = _networkx(followers)
    try:
        cycle = nx.find_cycle(graph)
    except nx.NetworkXNoCycle:
        index = {f.name: i for i, f in enumerate(followers)}
        ranked = nx.lexicographical_topological_sort(graph, key=lambda n: index.get(n, -1))
        assert leaders_first("R0", followers) == tuple(index[n] for n in ranked if n in index)
        return
    path = " -> ".join([*(u for u, _ in cycle), cycle[0][0]])
    with pytest.raises(FormationError) as caught:
        check_graph("R0", followers)
    assert caught.value.follower == cycle[-1][1]
    assert str(caught.value).endswith(f"the formation graph has a cycle: {path}")


def test_the_graph_is_still_a_networkx_digraph():
    formation = Formation("R0", tuple(_followers([[0], [0, 1]])), d=0.1)
    graph = formation.graph
    assert isinstance(graph, nx.DiGraph)
    assert sorted(graph.edges) == [("R0", "R1"), ("R0", "R2"), ("R1", "R2")]
    assert graph.edges["R1", "R2"]["law"] == formation.followers[1].law.kind
    assert formation.order == (0, 1)


def test_a_long_chain_is_checked_in_linear_time():
    chain = _followers([[i] for i in range(20_000)])
    assert leaders_first("R0", chain) == tuple(range(20_000))
