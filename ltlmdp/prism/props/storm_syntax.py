"""Storm's looser property syntax, recognised in PRISM's parse errors.

PRISM's grammar (kept here, with its precedence) takes a temporal operator after ``!``
or a Boolean operator only in parentheses, and has no glued operators; Storm's takes
``!F a`` (as ``!(F a)``), ``a | F b`` (as ``a | (F b)``), ``X a & X b`` (as
``X (a & (X b))``) and ``GF a`` (as ``G F a``). When a property fails to parse where
Storm's reading would succeed, :func:`storm_hint` says how to write it for PRISM
(``docs/properties.md`` lists every reading difference).

- :func:`storm_hint` -- the hint for a parse failure, or None
"""

from __future__ import annotations

import re
from collections.abc import Callable

__all__ = ["storm_hint"]

#: a temporal operator word, or several glued together (Storm's ``XX``, ``GF``, ``FGX``)
_WORD = re.compile(r"(?<![A-Za-z0-9_\"])([XFG]+)(\s*(?:<=|<|>=|>|=)\s*[A-Za-z0-9_.]+|\s*\[[^\]\[]*\])?\s*$")
#: a step bound after an operator word
_BOUND = re.compile(r"\s*(<=|<|>=|>|=|\[)")
#: the Boolean operators after which PRISM needs a temporal formula in parentheses and
#: Storm does not (Storm has no => or <=> between path formulas: "a" => F "b" is an error
#: in both)
_BINARY = re.compile(r"(&|\|)\s*$")
_CLOSE = ")]},;"
_OPEN = "([{"
#: how often the rewrite may repeat (one fix per temporal operator of a property)
_MAX_FIXES = 50
#: the longest statement that gets a hint (each fix parses it again)
MAX_STATEMENT = 5000


def storm_hint(text: str, pos: int, parses: Callable[[str], int | None]) -> str | None:
    """How to write for PRISM the property text that failed to parse at offset *pos*,
    if Storm's grammar reads it; else None.

    *parses* parses a text and returns None when it parses, else the offset of the next
    failure. The statement that failed (from the ``;`` before *pos* to the one after) is
    rewritten as Storm reads it, one failure at a time (a temporal operator after ``!``
    or a Boolean operator is parenthesised up to the end of its operand; glued operators
    are separated), until it parses; a statement longer than :data:`MAX_STATEMENT`
    characters gets no hint.
    """
    a, b = _statement(text, pos)
    if b - a > MAX_STATEMENT:
        return None
    original = text[a:b]
    fixed, at = original, pos - a
    first: str | None = None
    for _ in range(_MAX_FIXES):
        step = _fix(fixed, at)
        if step is None:
            return None
        fixed, advice = step
        first = first or advice
        nxt = parses(fixed)
        if nxt is None:
            break
        at = nxt
    else:
        return None
    whole = " ".join(re.sub(r'^\s*"[^"\n]*"\s*:', "", fixed).split())
    return (f"Storm's grammar reads this, PRISM's does not: {first} "
            f"(the whole property: {whole})")


def _statement(text: str, pos: int) -> tuple[int, int]:
    """The span of the statement holding offset *pos*: from after the ``;`` before it to
    the ``;`` after it (outside strings and comments: approximately, a ``;`` in a
    comment ends it early, and the rewritten statement then fails to parse: no hint)."""
    a = text.rfind(";", 0, pos) + 1
    b = text.find(";", pos)
    return a, (len(text) if b < 0 else b)


def _fix(text: str, pos: int) -> tuple[str, str] | None:
    """One rewrite at the failure at *pos*: (new text, advice), or None."""
    before = text[:pos]
    m = _WORD.search(before)
    if m is None:
        return None
    word, start = m.group(1), m.start(1)
    if word[-1] != "F" and _BOUND.match(text, m.end(1)):
        return None          # Storm bounds F only (G<=k, G[a,b], X<=k are errors there)
    if len(word) == 1 and not (_BINARY.search(text[:start]) or text[:start].rstrip().endswith("!")):
        return None
    end = _operand_end(text, start)
    spaced = " ".join(word)
    body = spaced + text[start + len(word):end]
    body = body.rstrip()
    tail = text[start:end][len(text[start:end].rstrip()):]
    prev = text[:start].rstrip()
    if prev.endswith("!") and not prev.endswith("!="):
        new = text[:start] + "(" + body + ")" + tail + text[end:]
        return new, f"write !({' '.join(body.split())})"
    b = _BINARY.search(text[:start])
    if b is not None:
        new = text[:start] + "(" + body + ")" + tail + text[end:]
        left = _group_start(text, b.start())
        shown = " ".join((text[left:start] + "(" + body + ")").split())
        return new, f"put the temporal operator in parentheses: {shown}"
    if len(word) > 1:
        new = text[:start] + spaced + text[start + len(word):]
        return new, f"{word!r} is not an operator, write {' '.join(body.split())}"
    return None


def _operand_end(text: str, start: int) -> int:
    """Where the operand of a unary temporal operator at *start* ends, as Storm reads it:
    at the end of its group (a closing bracket, ``,`` or ``;`` at its depth) or before a
    binary temporal operator (``U``, ``W``, ``R``) at its depth."""
    depth, i, n = 0, start, len(text)
    while i < n:
        c = text[i]
        if c == '"':
            j = text.find('"', i + 1)
            i = n if j < 0 else j + 1
            continue
        if c in _OPEN:
            depth += 1
        elif c in _CLOSE:
            if depth == 0:
                return i
            if c in ")]}":
                depth -= 1
        elif depth == 0 and c in "UWR" and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")) \
                and (i + 1 >= n or not (text[i + 1].isalnum() or text[i + 1] == "_")):
            return i
        i += 1
    return n


def _group_start(text: str, end: int) -> int:
    """The start of the group that holds offset *end* (after its opening bracket)."""
    depth, i = 0, end - 1
    while i >= 0:
        c = text[i]
        if c == '"':
            j = text.rfind('"', 0, i)
            i = j - 1 if j >= 0 else -1
            continue
        if c in _CLOSE[:3]:
            depth += 1
        elif c in _OPEN:
            if depth == 0:
                return i + 1
            depth -= 1
        elif c in ",;" and depth == 0:
            return i + 1
        i -= 1
    return 0
