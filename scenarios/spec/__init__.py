"""The scenario file: its format, reading and validation into a Scenario."""
