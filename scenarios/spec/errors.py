"""The one error a user sees for bad input: where it is and what is wrong."""


class ScenarioError(Exception):
    """Bad input: ``source`` (a file or argument), ``key`` (a dotted path in it, or empty) and
    what is wrong. Printed as one line; the CLI exits with code 2."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source
        self.key = key
        self.message = message
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


SHOWN = 60
"""The most characters of a user's value an error line repeats."""


def shown(value: object) -> str:
    """``value`` as an error line repeats it: its repr (control characters escaped), cut to
    :data:`SHOWN` characters."""
    text = repr(value)
    return text if len(text) <= SHOWN else text[: SHOWN - 1] + "…"
