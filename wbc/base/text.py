"""Text from users' files and from the network, made safe to print."""

from __future__ import annotations

import difflib


def one_line(text) -> str:
    """`text` with every unprintable character (newline, ESC, NEL, ...) escaped: one printable
    line, which cannot move a terminal's cursor or change its colours."""
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in str(text))


def table_text(value) -> str:
    """A name from a user's file (an obstacle's, a task's, a pair's, a rig's) for a rich table:
    one line of printable characters (`one_line`: a control character cannot drive the
    terminal), no markup."""
    from rich.markup import escape

    return escape(one_line(value))


def did_you_mean(name, choices, shown: int = 12) -> str:
    """The hint that ends a message naming a wrong `name`: '; did you mean 'X'?' with the
    closest of `choices`, or '; expected one of [...]' (the first `shown` of them, in their order)."""
    choices = [str(c) for c in choices]
    close = difflib.get_close_matches(str(name), choices, n=1)
    if close:
        return f"; did you mean '{one_line(close[0])}'?"
    more = ", ..." if len(choices) > shown else ""
    return f"; expected one of [{one_line(', '.join(repr(c) for c in choices[:shown]))}{more}]"
