"""The figures and the animation of a run (Agg)."""
