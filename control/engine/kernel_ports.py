"""How a kernel is made from its ports: its input symbols as the ports declare them, and the
function named by its symbols and outputs (every kernel is built with :data:`OPTIONS`)."""

from typing import Any

import casadi as ca

from formation.control.interface.signals import Port

OPTIONS = {"cse": True, "never_inline": True}


def label(symbol: ca.SX) -> str:
    """A symbol's name (a vector's elements are ``<name>_<k>``)."""
    first = str(symbol[0].name())
    return first if symbol.is_scalar() else first.rsplit("_", 1)[0]


def named(name: str, inputs: list[ca.SX], outputs: dict[str, ca.SX]) -> ca.Function:
    """A kernel whose inputs are named as their symbols and whose outputs as given."""
    names_in = [label(s) for s in inputs]
    return ca.Function(name, inputs, list(outputs.values()), names_in, list(outputs), OPTIONS)


def declared(ports: type[Port]) -> dict[Any, ca.SX]:
    """A kernel's input symbols, as ``ports`` declares them."""
    return {p: ca.SX.sym(p.label, p.size) for p in ports}
