"""The jobs a scenario is run for: the pipeline (plan, roll out, check), compare, analyze,
replay."""
