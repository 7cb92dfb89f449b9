"""Untrusted text in messages: control characters found, non-printables escaped, quotes cut."""

from __future__ import annotations

import unicodedata
from collections.abc import Iterable
from typing import Any

MAX_SHOWN = 60  # characters of a quoted value or name in a message
SHOWN_NAMES = 12  # names listed in a message before "... (N in all)"
# Control and format characters and the line and paragraph separators: each can end a line or
# hide text in a header, a template or a terminal.
CONTROL_CATEGORIES = frozenset({"Cc", "Cf", "Zl", "Zp"})


def control_character(text: str) -> str | None:
    """The first control character of ``text`` (see ``CONTROL_CATEGORIES``), or None."""
    return next((char for char in text if unicodedata.category(char) in CONTROL_CATEGORIES), None)


def code_point(char: str) -> str:
    """``U+000A`` for a character, as messages name one."""
    return f"U+{ord(char):04X}"


def _cut(text: str, limit: int | None) -> str:
    return text if limit is None or len(text) <= limit else text[:limit - 3] + "..."


def escaped(text: str, limit: int | None = MAX_SHOWN) -> str:
    """``text`` for a message: non-printable characters escaped as ``repr`` writes them, cut
    at ``limit`` characters (None: not cut)."""
    return _cut("".join(char if char.isprintable() else repr(char)[1:-1] for char in text), limit)


def shown(value: Any) -> str:
    """``repr(value)`` for a message (quoted, non-printables escaped), cut at ``MAX_SHOWN``."""
    return _cut(repr(value), MAX_SHOWN)


def listed(names: Iterable[str]) -> str:
    """Names for a message: escaped and cut, at most ``SHOWN_NAMES`` of them."""
    names = list(names)
    text = ", ".join(escaped(name) for name in names[:SHOWN_NAMES])
    return text if len(names) <= SHOWN_NAMES else f"{text}, ... ({len(names)} in all)"


def one_line(error: Exception) -> str:
    """A parser's error as one escaped line of at most 200 characters."""
    text = " ".join(str(error).split())
    return escaped(text, 200) if text else type(error).__name__
