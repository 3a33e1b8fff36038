"""The generated C, Makefile and README text's fixed parts: files in ``templates/`` whose
``@NAME@`` fields are filled from the controller's description. Rendering is strict both ways:
a field the template has and the caller did not give, or one given that the template lacks,
is an error, so a template and its caller cannot drift apart silently."""

import re
from importlib import resources

FIELD = re.compile(r"@([A-Z][A-Z0-9_]*)@")
"""A field: ``@`` a capitalised name ``@`` (autoconf's ``.in`` convention; C, Makefiles and
Markdown do not write that otherwise)."""


class TemplateError(ValueError):
    """A template and the fields given to it disagree: ``missing`` it has and were not given,
    ``unused`` were given and it does not have."""

    def __init__(self, name: str, *, missing: frozenset[str], unused: frozenset[str]) -> None:
        super().__init__(
            f"template {name}: fields missing {sorted(missing)}, not in it {sorted(unused)}"
        )
        self.missing = missing
        self.unused = unused


def template_text(name: str) -> str:
    """The text of ``templates/<name>`` as installed."""
    folder = resources.files("formation.control.engine").joinpath("templates")
    return folder.joinpath(name).read_text()


def fields(text: str) -> frozenset[str]:
    """The names of the fields in ``text``."""
    return frozenset(FIELD.findall(text))


def fill(text: str, values: dict[str, str], *, name: str = "<text>") -> str:
    """``text`` with each ``@NAME@`` replaced by ``values[NAME]`` (inserted as they are: a
    value is never itself scanned for fields)."""
    wanted = fields(text)
    if wanted != frozenset(values):
        raise TemplateError(name, missing=wanted - set(values), unused=frozenset(values) - wanted)
    return FIELD.sub(lambda found: values[found.group(1)], text)


def render(name: str, values: dict[str, str]) -> str:
    """``templates/<name>`` filled with ``values``."""
    return fill(template_text(name), values, name=name)
