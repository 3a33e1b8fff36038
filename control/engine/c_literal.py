"""C string literals that hold exactly the text they were made from, whatever it holds: every
place that writes text into generated C writes it through :func:`c_string`."""

PLAIN = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789 _-.+")
"""What a C string literal holds as itself; every other byte is written as an escape."""


def c_string(text: str) -> str:
    """``text`` as a C99 string literal: the :data:`PLAIN` characters as themselves, every other
    byte of its UTF-8 as a three-digit octal escape (which no following digit extends). So no
    quote, backslash, line break, ``?`` (of a trigraph such as ``??/``) or comment marker
    reaches the compiler as itself. Raises ValueError for a NUL, which would end the string."""
    if "\0" in text:
        raise ValueError("a C string cannot hold a NUL character")
    return '"' + "".join(chr(b) if chr(b) in PLAIN else f"\\{b:03o}" for b in text.encode()) + '"'
