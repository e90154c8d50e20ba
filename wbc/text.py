"""Text from users' files and from the network, made safe to print."""

from __future__ import annotations


def one_line(text) -> str:
    """`text` with every unprintable character (newline, ESC, NEL, ...) escaped: one printable
    line, which cannot move a terminal's cursor or change its colours."""
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in str(text))
