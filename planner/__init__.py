"""The lead robot's optimal motion planner (direct collocation with CasADi/Ipopt).

Not part of this version yet: scenarios give the leader's motion as lines and arcs."""
