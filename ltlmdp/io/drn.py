"""Storm's explicit DRN format (``.drn``, gzip-compressed ``.drn.gz``).

A DRN file is a short header followed by the model::

    // Exported by storm
    @type: MDP
    @value_type: rational
    @parameters

    @reward_models
    steps
    @nr_states
    2
    @nr_choices
    3
    @model
    state 0 [1] init "a label"
    //[x=0]
    \taction go
    \t\t0 : 1/3
    \t\t1 : 2/3
    \taction __NOLABEL__
    \t\t0 : 1
    state 1 [0] goal
    //[x=1]
    \taction stay
    \t\t1 : 1

``init`` marks the initial states (and stays a label, as in Storm). A comment
line ``//...`` right after a ``state`` line is kept as that state's name (tabs
become spaces). State rewards ``[r1, r2]`` are kept as :attr:`MDP.state_rewards`,
one array per name of ``@reward_models``, action rewards ``action a [r1, r2]`` as
:attr:`MDP.action_rewards` (0 for a choice without them).
A DTMC may omit the ``action`` lines. Probabilities are decimals or exact
fractions ``a/b`` (converted to the nearest double).

The reader is vectorised: the body is classified and its numbers parsed with
numpy over the whole byte buffer, not line by line in Python.
"""

from __future__ import annotations

import gzip
import logging
import os
import re
import zlib
from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

import numpy as np

from ltlmdp.errors import FormatError, ModelError
from ltlmdp.mdp import MDP, index_dtype
from ltlmdp.util import atomic_output, read_input_bytes

__all__ = ["read_drn", "write_drn"]

logger = logging.getLogger(__name__)

Deadlocks = Literal["error", "selfloop"]
#: action name Storm uses for a choice without a label
NOLABEL = "__NOLABEL__"

_SPACE, _TAB, _NL, _CR = 32, 9, 10, 13
_COLON, _SLASH, _DOT = ord(":"), ord("/"), ord(".")
_P10 = 10.0 ** np.arange(23)
#: bytes that belong to a number token of a transition line (not blank, ':' or '/')
_TOKEN_BYTE = np.ones(256, dtype=bool)
_TOKEN_BYTE[: _SPACE + 1] = False
_TOKEN_BYTE[[_COLON, _SLASH]] = False
#: longest digit string converted by the vectorised path (int64 holds 18 digits)
_MAX_FAST_DIGITS = 18
#: larger mantissas are not exact doubles; such tokens are converted by float()
_EXACT_LIMIT = 2 ** 53
#: tokens converted by float() are first grouped by text when at most this many 8-byte words long
_DEDUP_WORDS = 3


# ====================================================================== sources
def _read_source(source: str | os.PathLike[str] | bytes, name: str | None,
                 what: str) -> tuple[bytes, str]:
    """The raw bytes of *source* (a path, or the text itself) and its display name.

    A ``str`` that contains a newline is taken as the text itself, any other
    ``str`` or path-like as a file name. Gzip data is decompressed.
    """
    if isinstance(source, bytes | bytearray):
        data, src = bytes(source), name or "<string>"
    elif isinstance(source, str) and "\n" in source:
        data, src = source.encode("utf-8"), name or "<string>"
    else:
        src = name or str(source)
        data = read_input_bytes(source, f"{what} file", FormatError, src)
    if data[:2] == b"\x1f\x8b":
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError, zlib.error) as exc:
            raise FormatError(f"corrupt or truncated gzip data ({exc}); expected a complete "
                              f"gzip-compressed {what} file", source=src) from None
    _check_text(data, src, what)
    return data, src


def _check_text(data: bytes, src: str, what: str) -> None:
    """FormatError unless *data* is non-empty UTF-8 text without NUL bytes."""
    if re.match(rb"\s*\Z", data):
        raise FormatError(f"empty file (expected a {what} file)", source=src, line=1)
    nul = data.find(b"\x00")
    if nul >= 0:
        raise FormatError(f"binary data (a NUL byte); expected a {what} text file",
                          source=src, line=data.count(b"\n", 0, nul) + 1)
    try:
        if not data.isascii():
            data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError(
            f"binary data (byte 0x{data[exc.start]:02x} is not UTF-8); expected a {what} text file",
            source=src, line=data.count(b"\n", 0, exc.start) + 1) from None


# ================================================================ byte buffers
@dataclass
class _Lines:
    """Line boundaries of a byte buffer: line ``i`` is ``buf[start[i]:end[i]]``.

    ``end[i]`` is the position of its newline (the buffer always ends with one),
    ``lead[i]`` the position of its first non-blank byte (``== end`` for a blank line).
    """

    buf: np.ndarray
    start: np.ndarray
    end: np.ndarray
    lead: np.ndarray

    @classmethod
    def of(cls, data: bytes | memoryview) -> "_Lines":
        raw = np.frombuffer(data, dtype=np.uint8)
        size = len(raw) + (0 if len(raw) and raw[-1] == _NL else 1)
        # one copy, with 8 bytes of padding so that fixed look-aheads never run off the end
        buf = np.full(size + 8, _NL, dtype=np.uint8)
        buf[: len(raw)] = raw
        end = np.flatnonzero(buf[:size] == _NL)
        start = np.empty_like(end)
        start[0] = 0
        start[1:] = end[:-1] + 1
        lead = start.copy()
        for _ in range(16):  # skip up to 16 leading blanks, vectorised
            c = buf[lead]
            blank = ((c == _SPACE) | (c == _TAB) | (c == _CR)) & (lead < end)
            if not blank.any():
                break
            lead = lead + blank
        else:
            c = buf[lead]
            deep = np.flatnonzero(((c == _SPACE) | (c == _TAB) | (c == _CR)) & (lead < end))
            for i in deep.tolist():  # rare: very deep indentation
                j = int(lead[i])
                while j < end[i] and buf[j] in (_SPACE, _TAB, _CR):
                    j += 1
                lead[i] = j
        return cls(buf, start, end, lead)

    def __len__(self) -> int:
        return len(self.start)

    def starts_with(self, word: bytes, among: np.ndarray | None = None) -> np.ndarray:
        """Indices of the lines (of *among*, default all) whose first non-blank bytes
        are *word* followed by a blank or the line's end."""
        idx = np.arange(len(self.lead)) if among is None else among
        pos = self.lead[idx]
        m = pos + len(word) <= self.end[idx]
        for k, ch in enumerate(word):
            m &= self.buf[pos + k] == ch
        after = self.buf[pos + len(word)]
        m &= (after == _SPACE) | (after == _TAB) | (after == _CR) | (after == _NL)
        return idx[m]

    def text(self, i: int) -> str:
        return bytes(self.buf[self.start[i]: self.end[i]]).decode("utf-8", "replace").rstrip("\r")

    def span_mask(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _span_mask(len(self.buf), a, b)

    def texts(self, a: np.ndarray, b: np.ndarray) -> list[str]:
        """The decoded texts of spans ``[a[k], b[k])`` (each ``b[k]`` a newline), in bulk."""
        return _joined(self.buf, a, b).split("\n")[:-1] if len(a) else []

    def joined(self, a: np.ndarray, b: np.ndarray) -> str:
        return _joined(self.buf, a, b)

    def compact(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The spans ``[a[k], b[k])`` (each ``b[k]`` a newline) copied into a small buffer.

        Returns ``(sub, lo, hi)``: span ``k`` is ``sub[lo[k]:hi[k]]``, followed by a
        newline; ``sub`` starts with a newline and ends with padding.
        """
        keep = self.span_mask(a, b)
        keep[b] = True
        pad = np.full(8, _NL, dtype=np.uint8)
        sub = np.concatenate([pad[:1], self.buf[keep], pad])
        lens = b - a
        lo = np.empty(len(a), dtype=np.int64)
        lo[0] = 1
        np.cumsum(lens[:-1] + 1, out=lo[1:])
        lo[1:] += 1
        return sub, lo, lo + lens


def _span_mask(nbytes: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mask of the bytes inside the disjoint, sorted spans ``[a[k], b[k])``."""
    cuts = np.empty(2 * len(a) + 2, dtype=np.int64)
    cuts[0] = 0
    cuts[1:-1:2] = a
    cuts[2:-1:2] = b
    cuts[-1] = nbytes
    flags = np.zeros(len(cuts) - 1, dtype=bool)
    flags[1::2] = True
    return np.repeat(flags, np.diff(cuts))


def _joined(buf: np.ndarray, a: np.ndarray, b: np.ndarray) -> str:
    """The spans ``[a[k], b[k])`` of *buf* decoded, each followed by its newline ``buf[b[k]]``."""
    keep = _span_mask(len(buf), a, b)
    keep[b] = True
    return bytes(buf[keep]).decode("utf-8", "replace")


def _tokens(inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and ends of the maximal runs of True in *inside* (``inside[0]`` must be False)."""
    a, b = inside[1:], inside[:-1]
    starts = np.flatnonzero(a & ~b) + 1
    ends = np.flatnonzero(b & ~a) + 1
    if len(ends) < len(starts):  # a run reaching the very end
        ends = np.append(ends, len(inside))
    return starts, ends


def _numbers(buf: np.ndarray, ts: np.ndarray, te: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parse the tokens ``buf[ts[k]:te[k]]`` as numbers, vectorised.

    Returns ``(values, is_int, ok)``: ``ok[k]`` is False for a token that is not
    a plain decimal (digits with at most one ``.``) whose digits form an
    integer of at most 2**53; its
    value is NaN and the caller converts it by other means. ``is_int`` marks
    tokens of digits only. Values are correctly rounded: mantissa and power of
    ten are exact doubles, so the one division rounds once, as ``float()`` does.

    Tokens are processed in groups of equal length, each as a small 2-D array.
    """
    n = len(ts)
    lens = te - ts
    values = np.full(n, np.nan)
    is_int = np.zeros(n, dtype=bool)
    ok = np.zeros(n, dtype=bool)
    if n == 0:
        return values, is_int, ok
    widths = np.flatnonzero(np.bincount(lens))
    for width in widths.tolist():
        if width == 0 or width > _MAX_FAST_DIGITS + 1:
            continue
        g = np.flatnonzero(lens == width) if len(widths) > 1 else np.arange(n)
        start = ts[g]
        k = len(g)
        # one column at a time: small arrays, no (k, width) index matrix
        mant = np.zeros(k, dtype=np.int64)
        good = np.ones(k, dtype=bool)
        n_dot = np.zeros(k, dtype=np.int64)
        dot_col = np.full(k, width - 1, dtype=np.int64)
        for j in range(width):
            c = buf[start + j]
            d = c - np.uint8(48)          # wraps around for bytes below '0'
            digit = d < 10
            if digit.all():
                mant = mant * 10 + d
                continue
            dot = c == _DOT
            good &= digit | dot
            n_dot += dot
            dot_col[dot] = j
            mant = np.where(digit, mant * 10 + d, mant)
        n_digits = width - n_dot
        good &= (n_dot <= 1) & (n_digits >= 1) & (n_digits <= _MAX_FAST_DIGITS)
        good &= mant <= _EXACT_LIMIT
        n_dec = np.where(n_dot > 0, width - 1 - dot_col, 0)
        values[g] = np.where(good, mant.astype(np.float64) / _P10[n_dec], np.nan)
        is_int[g] = good & (n_dot == 0)
        ok[g] = good
    return values, is_int, ok


def _scalar(text: str) -> float:
    """One number: a decimal, or an exact fraction ``a/b``; ValueError otherwise."""
    if "/" in text:
        a, _, b = text.partition("/")
        return float(Fraction(int(a), int(b)))
    v = float(text)
    return v


def _located(err: ModelError, src: str, state_line: np.ndarray | None,
             choice_line: np.ndarray | None) -> ModelError:
    """Fill in the file and the line that defined the offending state/choice."""
    line = None
    if err.choice is not None and choice_line is not None and 0 <= err.choice < len(choice_line):
        line = int(choice_line[err.choice])
    elif err.state is not None and state_line is not None and 0 <= err.state < len(state_line):
        line = int(state_line[err.state])
    return err.located(src, line)  # type: ignore[return-value]


# ====================================================================== reader
_HEADER_WORDS = ("@type", "@value_type", "@parameters", "@placeholders", "@reward_models",
                 "@nr_states", "@nr_choices", "@model")
_LABEL_TOKEN = re.compile(r'"([^"]*)"|(\S+)')


@dataclass
class _Header:
    kind: Literal["mdp", "dtmc"] = "mdp"
    value_type: str = "double"
    reward_models: tuple[str, ...] = ()
    nr_states: int | None = None
    nr_states_line: int = 0
    nr_choices: int | None = None
    nr_choices_line: int = 0
    body_offset: int = 0   # byte offset of the first line after @model
    body_line: int = 0     # 1-based file line number of that first line


def _parse_header(data: bytes, src: str) -> _Header:
    h = _Header()
    pos, lineno = 0, 0
    seen_type = False

    def next_line() -> str | None:
        nonlocal pos, lineno
        if pos >= len(data):
            return None
        nl = data.find(b"\n", pos)
        nl = len(data) if nl < 0 else nl
        text = data[pos:nl].decode("utf-8").strip()
        pos = nl + 1
        lineno += 1
        return text

    def value_line(word: str) -> str:
        v = next_line()
        if v is None:
            raise FormatError(f"file ends after {word} (expected its value on the next line)",
                              source=src, line=lineno)
        return v

    def count(word: str) -> int:
        v = value_line(word)
        if not v.isdigit():
            raise FormatError(f"{word} {v!r} is not a count (expected a non-negative integer)",
                              source=src, line=lineno)
        return int(v)

    while True:
        text = next_line()
        if text is None:
            raise FormatError("no @model section (expected a DRN header ending with '@model'; "
                              "truncated file?)", source=src, line=max(lineno, 1))
        if not text or text.startswith("//"):
            continue
        word, _, rest = text.partition(":") if text.startswith("@type") or text.startswith(
            "@value_type") else (text.split()[0], "", "")
        word = word.strip()
        if not seen_type and word != "@type":
            raise FormatError(f"unexpected {text[:40]!r} (expected a Storm DRN header starting "
                              "with '@type: MDP' or '@type: DTMC')", source=src, line=lineno)
        if word == "@type":
            t = rest.strip().upper()
            if t not in ("MDP", "DTMC"):
                raise FormatError(f"unsupported model type {rest.strip()!r} (expected MDP or DTMC)",
                                  source=src, line=lineno)
            h.kind = "mdp" if t == "MDP" else "dtmc"
            seen_type = True
        elif word == "@value_type":
            v = rest.strip().lower()
            if v not in ("double", "rational"):
                raise FormatError(f"unsupported value type {rest.strip()!r} "
                                  "(expected double or rational)", source=src, line=lineno)
            h.value_type = v
        elif word == "@parameters":
            v = value_line(word)
            if v:
                raise FormatError(f"parametric model (parameters {v!r}) is not supported "
                                  "(expected an empty @parameters line)", source=src, line=lineno)
        elif word == "@placeholders":
            raise FormatError("@placeholders (parametric values) are not supported",
                              source=src, line=lineno)
        elif word == "@reward_models":
            h.reward_models = tuple(value_line(word).split())
        elif word == "@nr_states":
            h.nr_states = count(word)
            h.nr_states_line = lineno
        elif word == "@nr_choices":
            h.nr_choices = count(word)
            h.nr_choices_line = lineno
        elif word == "@model":
            break
        else:
            raise FormatError(f"unknown header entry {word!r} (expected one of "
                              f"{', '.join(_HEADER_WORDS)})", source=src, line=lineno)
    if h.nr_states is None:
        raise FormatError("header without @nr_states (expected '@nr_states' and the number "
                          "of states before '@model')", source=src, line=lineno)
    h.body_offset = pos
    h.body_line = lineno + 1
    return h


def read_drn(source: str | os.PathLike[str] | bytes, *, deadlocks: Deadlocks = "error",
             name: str | None = None) -> MDP:
    """Read a model in Storm's DRN format.

    Parameters
    ----------
    source :
        A file name (``.drn`` or gzip-compressed ``.drn.gz``; gzip is recognised by
        its magic bytes), or the DRN text itself (a ``str`` containing a newline,
        or ``bytes``).
    deadlocks :
        ``"error"`` (default) rejects a state without choices; ``"selfloop"``
        gives it a self-loop (see :meth:`MDP.from_arrays`).
    name :
        The name used in error messages (default: the file name or ``<string>``).

    Returns
    -------
    MDP
        With ``kind`` from ``@type``, labels from the state lines (``init``
        included), state names from the valuation comments, state rewards.

    Raises
    ------
    InputFileNotFound
        If the file does not exist.
    FormatError, ModelError
        For malformed input; ``str(err)`` is ``FILE:LINE: what was wrong (expected ...)``.

    Examples
    --------
    >>> m = read_drn("@type: DTMC\\n@nr_states\\n1\\n@model\\nstate 0 init\\n\\t\\t0 : 1\\n")
    >>> m.n_states, m.kind, m.label_names()
    (1, 'dtmc', ['init'])
    """
    data, src = _read_source(source, name, "Storm DRN")
    header = _parse_header(data, src)
    return _parse_body(data, header, src, deadlocks)


#: the body is parsed in blocks of about this many bytes (cut at line ends), so that the
#: per-line tables and the parser's temporaries stay small whatever the file's size
BODY_BLOCK_BYTES = 1 << 21


@dataclass
class _Body:
    """What the blocks of a DRN body have produced so far (see :func:`_parse_body`)."""

    n_states: int = 0
    n_openers: int = 0
    #: per block: file lines of the state lines, of the choice openers; owner state and
    #: action id of each opener; transitions (successors, probabilities) and per-opener counts
    state_line: list = None  # type: ignore[assignment]
    opener_line: list = None  # type: ignore[assignment]
    opener_state: list = None  # type: ignore[assignment]
    opener_action: list = None  # type: ignore[assignment]
    succ: list = None  # type: ignore[assignment]
    prob: list = None  # type: ignore[assignment]
    counts: list = None  # type: ignore[assignment]
    label_masks: list = None  # type: ignore[assignment]
    rewards: list = None  # type: ignore[assignment]
    names: list = None  # type: ignore[assignment]
    #: the last state/action line seen: ("state", state index, file line, is it an opener)
    #: or ("action", opener index); None before the first
    last: tuple | None = None
    #: the state whose line ended the previous block (its name comment may open the next)
    name_pending: int = -1
    #: states with transitions right under their state line / with action lines
    direct_states: list = None  # type: ignore[assignment]
    action_states: list = None  # type: ignore[assignment]
    #: per block: the action-reward row of each opener; the distinct rows (row 0: zeros)
    #: and the reward text of each
    opener_reward: list = None  # type: ignore[assignment]
    reward_rows: list = None  # type: ignore[assignment]
    reward_of_text: dict = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        for f in ("state_line", "opener_line", "opener_state", "opener_action", "succ", "prob",
                  "counts", "label_masks", "rewards", "names", "direct_states", "action_states",
                  "opener_reward", "reward_rows"):
            setattr(self, f, [])
        self.reward_of_text = {}


def _parse_body(data: bytes, h: _Header, src: str, deadlocks: Deadlocks) -> MDP:
    """The model of a DRN body, parsed block by block (:data:`BODY_BLOCK_BYTES`)."""
    acc = _Body()
    actions: dict[str, int] = {}
    pos, line = h.body_offset, h.body_line
    total = len(data)
    while pos < total:
        stop = min(pos + BODY_BLOCK_BYTES, total)
        if stop < total:
            nl = data.find(b"\n", stop - 1)
            stop = total if nl < 0 else nl + 1
        block = memoryview(data)[pos:stop]
        line = _parse_block(block, line, acc, actions, h, src)
        pos = stop
    return _assemble(acc, actions, h, src, deadlocks, line)


def _parse_block(block: memoryview, base: int, acc: _Body, actions: dict[str, int],
                 h: _Header, src: str) -> int:
    """Parse the whole lines of *block* (file line *base* first) into *acc*; returns the
    file line after the block."""
    L = _Lines.of(block)
    n_lines = len(L)
    buf = L.buf
    lead_ch = buf[L.lead]
    blank = L.lead >= L.end
    kind = np.zeros(n_lines, dtype=np.int8)  # 0 other, 1 state, 2 action, 3 transition, 4 skip
    kind[L.starts_with(b"state", np.flatnonzero(lead_ch == ord("s")))] = 1
    kind[L.starts_with(b"action", np.flatnonzero(lead_ch == ord("a")))] = 2
    kind[((lead_ch >= 48) & (lead_ch <= 57)) | (lead_ch == ord("-"))] = 3
    slash_lead = np.flatnonzero(lead_ch == _SLASH)
    comment = slash_lead[buf[L.lead[slash_lead] + 1] == _SLASH]
    kind[comment] = 4
    kind[blank] = 4
    other = np.flatnonzero(kind == 0)
    if len(other):
        i = int(other[0])
        raise FormatError(f"unexpected line {L.text(i).strip()[:40]!r} (expected 'state N', "
                          "'action NAME', 'SUCC : PROB' or a // comment)",
                          source=src, line=base + i)
    S = np.flatnonzero(kind == 1)
    A = np.flatnonzero(kind == 2)
    T = np.flatnonzero(kind == 3)
    first_state = acc.n_states
    nr_states = h.nr_states or 0
    if first_state + len(S) > nr_states:
        k = nr_states - first_state
        raise FormatError(f"more state blocks than @nr_states = {nr_states} "
                          f"(expected {nr_states})", source=src, line=base + int(S[k]))

    # ---------------------------------------------------------- state lines
    if len(S):
        masks, rew, lacking = _state_lines(L, S, h, src, base, first_state)
        acc.label_masks.append((len(S), masks))
        acc.rewards.append((rew, lacking))
        acc.state_line.append(base + S)

    # ---------------------------------------------- state names from comments
    if len(comment):
        named = np.zeros(n_lines, dtype=bool)  # lines right after a state line
        named[S[S + 1 < n_lines] + 1] = True
        owner = np.searchsorted(S, comment, side="right") - 1 + first_state
        if acc.name_pending >= 0:  # the previous block ended with a state line
            named[0] = True
            owner[comment == 0] = acc.name_pending
        C = comment[named[comment]]
        if len(C):
            text = L.joined(L.lead[C] + 2, L.end[C]).replace("\t", " ").replace("\r", "")
            names = text.split("\n")[:-1]
            if text.startswith(" ") or " \n" in text or "\n " in text:
                names = [t.strip() for t in names]
            acc.names.append((owner[named[comment]], names))
    acc.name_pending = (first_state + len(S) - 1) if len(S) and S[-1] == n_lines - 1 else -1

    # ------------------------------------------------------ choice structure
    # for every line, the last state/action line at or before it (-1: none in this block)
    struct = np.where((kind == 1) | (kind == 2), np.arange(n_lines, dtype=np.int64), -1)
    np.maximum.accumulate(struct, out=struct)
    prev = struct[T]
    is_state_line = kind == 1
    direct_lines = np.unique(prev[(prev >= 0) & is_state_line[np.maximum(prev, 0)]])
    carry_direct = len(T) > 0 and prev[0] < 0 and acc.last is not None and acc.last[0] == "state"
    if len(T) and prev[0] < 0 and acc.last is None:
        raise FormatError("transition before the first state (expected 'state N' first)",
                          source=src, line=base + int(T[0]))
    # openers of this block: its action lines and its state lines with transitions right under
    # them, in line order; plus, first, a state line of an earlier block whose transitions
    # start here
    openers = np.union1d(A, direct_lines) if len(direct_lines) else A
    state_of_line = np.cumsum(is_state_line) - 1 + first_state  # state owning each line
    if len(A) and state_of_line[A[0]] < 0:
        raise FormatError("action before the first state (expected 'state N' first)",
                          source=src, line=base + int(A[0]))
    o_state = state_of_line[openers] if len(openers) else np.zeros(0, dtype=np.int64)
    o_line = base + openers
    is_action = kind[openers] == 2 if len(openers) else np.zeros(0, dtype=bool)
    o_action = np.full(len(openers), -1, dtype=np.int32)  # -1: no action line (NOLABEL)
    o_reward = np.zeros(len(openers), dtype=np.int64)      # row 0: no action rewards
    if not acc.reward_rows:
        acc.reward_rows.append([0.0] * len(h.reward_models))
    if len(A):
        o_action[is_action], o_reward[is_action] = _action_ids(L, A, actions, src, base, h, acc)
    if carry_direct and not acc.last[3]:  # type: ignore[index]
        _, st, st_line, _ = acc.last  # type: ignore[misc]
        o_state = np.concatenate([[st], o_state])
        o_line = np.concatenate([[st_line], o_line])
        o_action = np.concatenate([np.array([-1], dtype=np.int32), o_action])
        o_reward = np.concatenate([np.zeros(1, dtype=np.int64), o_reward])
        acc.direct_states.append(np.array([st], dtype=np.int64))
        acc.last = ("state", st, st_line, True)
        carried = 1
    else:
        carried = 0
    if len(direct_lines):
        acc.direct_states.append(state_of_line[direct_lines])
    if len(A):
        acc.action_states.append(state_of_line[A])
    acc.opener_state.append(o_state)
    acc.opener_line.append(o_line)
    acc.opener_action.append(o_action)
    acc.opener_reward.append(o_reward)

    # ---------------------------------------------------------- transitions
    if len(T):
        succ, prob = _parse_transitions(L, T, src, base)
        _check_transitions(succ, prob, nr_states, T, base, src)
        # kept in the model's index type (int32 when the states allow): the block's int64
        # is the only copy of that width, and it is freed with the block
        acc.succ.append(succ.astype(index_dtype(nr_states), copy=False))
        acc.prob.append(prob)
        # the opener of each transition: its rank among this block's openers, or the last
        # opener of an earlier block (rank -1 + carried)
        rank = np.searchsorted(openers, prev, side="right") - 1 + carried
        if carried:
            rank[prev < 0] = 0
        cnt = np.bincount(rank + 1, minlength=len(o_state) + 1)
        acc.counts.append(cnt)  # cnt[0]: transitions of an earlier block's last opener
    else:
        acc.counts.append(np.zeros(len(o_state) + 1, dtype=np.int64))
    # the last state/action line, for the next block
    if len(S) or len(A):
        last = int(struct[-1])
        if kind[last] == 1:
            st = int(state_of_line[last])
            acc.last = ("state", st, base + last, bool(len(direct_lines)) and
                        bool(np.any(direct_lines == last)))
        else:
            acc.last = ("action", acc.n_openers + len(o_state) - 1)
    acc.n_states = first_state + len(S)
    acc.n_openers += len(o_state)
    return base + n_lines


def _action_ids(L: _Lines, A: np.ndarray, actions: dict[str, int], src: str, base: int,
                h: _Header, acc: _Body) -> tuple[np.ndarray, np.ndarray]:
    """The id in *actions* (extended as needed) of each action line ``A``'s name, and the
    row of its rewards ``[r1, r2, ...]`` in ``acc.reward_rows`` (0: none, all zeros).

    The lines' texts after ``action`` are grouped by text first (:func:`_group_spans`),
    so that each distinct one is decoded once.
    """
    a, b = L.lead[A] + 6, L.end[A]
    groups = _group_spans(L.buf, a, b)
    if groups is None:
        rep, inv = np.arange(len(A)), np.arange(len(A))
    else:  # in order of first appearance, as the names are numbered
        rep, inv = groups
        order = np.argsort(rep)
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        rep, inv = rep[order], rank[inv]
    texts = L.texts(a[rep], b[rep])
    ids = np.empty(len(rep), dtype=np.int32)
    rows = np.zeros(len(rep), dtype=np.int64)
    for j, t in enumerate(texts):
        name, bracket, rest = t.partition("[")
        name = name.strip()
        line = base + int(A[rep[j]])
        if not name:
            raise FormatError("action line without a name (expected 'action NAME')",
                              source=src, line=line)
        ids[j] = actions.setdefault(name, len(actions))
        if bracket:
            text = rest.partition("]")[0]
            if text not in acc.reward_of_text:
                try:
                    vals = [_scalar(x) for x in text.split(",")]
                except (ValueError, ZeroDivisionError):
                    raise FormatError(f"action reward [{text}] is not a list of numbers",
                                      source=src, line=line) from None
                if len(vals) != len(h.reward_models):
                    raise FormatError(f"{len(vals)} action reward(s) for "
                                      f"{len(h.reward_models)} reward model(s) (expected one "
                                      "per name in @reward_models)", source=src, line=line)
                acc.reward_of_text[text] = len(acc.reward_rows)
                acc.reward_rows.append(vals)
            rows[j] = acc.reward_of_text[text]
    return ids[inv], rows[inv]


def _assemble(acc: _Body, actions: dict[str, int], h: _Header, src: str, deadlocks: Deadlocks,
              end_line: int) -> MDP:
    """The model from the blocks' results, with the checks that need the whole body."""
    n = acc.n_states
    nr_states = h.nr_states or 0
    if n < nr_states:
        raise FormatError(f"file ends after {n} of {nr_states} states (expected @nr_states "
                          "state blocks; truncated file?)", source=src, line=end_line - 1)
    if n == 0:
        raise FormatError("no states (expected @nr_states > 0)", source=src,
                          line=h.nr_states_line)
    state_line = np.concatenate(acc.state_line)
    # labels: one mask per label over all states
    label_states: dict[str, np.ndarray] = {}
    offset = 0
    for count, masks in acc.label_masks:
        for lab, m in masks.items():
            if lab not in label_states:
                label_states[lab] = np.zeros(n, dtype=bool)
            label_states[lab][offset: offset + count] = m
        offset += count
    init = np.flatnonzero(label_states["init"]) if "init" in label_states else np.zeros(0, np.int64)
    if not len(init):
        raise FormatError("no state is labelled 'init' (expected at least one initial state)",
                          source=src, line=int(state_line[0]))
    rewards = None
    if any(r is not None for r, _ in acc.rewards):
        lacking = np.concatenate([lk for _, lk in acc.rewards])
        if lacking.any():
            raise FormatError("state without rewards in a model with state rewards "
                              "(expected '[r1, ...]' after the state number)",
                              source=src, line=int(state_line[int(np.argmax(lacking))]))
        table = np.concatenate([r for r, _ in acc.rewards])
        rewards = {r: table[:, i] for i, r in enumerate(h.reward_models)}
    state_names = None
    if acc.names:
        owners = np.concatenate([o for o, _ in acc.names])
        names = [t for _, ts in acc.names for t in ts]
        if len(owners) == n and np.array_equal(owners, np.arange(n)):
            state_names = names
        else:
            state_names = [""] * n
            for o, t in zip(owners.tolist(), names):
                state_names[o] = t
    if sum(len(s) for s in acc.succ) == 0:
        raise FormatError("no transitions (expected lines 'SUCC : PROB')", source=src,
                          line=end_line - 1)
    per_opener = np.concatenate([c[1:] for c in acc.counts])
    # a block's leading count belongs to the last opener of the blocks before it
    n_before = 0
    for c in acc.counts:
        if c[0]:
            per_opener[n_before - 1] += c[0]
        n_before += len(c) - 1
    opener_state = np.concatenate(acc.opener_state)
    choice_line = np.concatenate(acc.opener_line)
    n_choices = len(opener_state)
    if h.nr_choices is not None and n_choices != h.nr_choices:
        raise FormatError(f"{n_choices} choices but @nr_choices says {h.nr_choices} "
                          f"(expected {h.nr_choices}; truncated file?)", source=src,
                          line=h.nr_choices_line)
    if acc.direct_states and acc.action_states:
        both = np.intersect1d(np.concatenate(acc.direct_states),
                              np.concatenate(acc.action_states))
        if len(both):
            raise FormatError("transitions directly under a state that also has action lines "
                              "(expected every transition of this state under an 'action' line)",
                              source=src, line=int(state_line[both[0]]))
    rs_type, ip_type = index_dtype(n_choices), index_dtype(int(per_opener.sum()))
    row_starts = np.zeros(n + 1, dtype=rs_type)
    np.cumsum(np.bincount(opener_state, minlength=n), dtype=rs_type, out=row_starts[1:])
    indptr = np.zeros(n_choices + 1, dtype=ip_type)
    np.cumsum(per_opener, dtype=ip_type, out=indptr[1:])
    action_idx = np.concatenate(acc.opener_action)
    direct = action_idx < 0
    if direct.any() or not actions:
        action_idx[direct] = actions.setdefault(NOLABEL, len(actions))
    succ = acc.succ[0] if len(acc.succ) == 1 else np.concatenate(acc.succ)
    acc.succ.clear()
    prob = acc.prob[0] if len(acc.prob) == 1 else np.concatenate(acc.prob)
    acc.prob.clear()
    action_rewards = None
    if len(acc.reward_rows) > 1:   # some action line had rewards: 0 for the others
        table_r = np.array(acc.reward_rows, dtype=np.float64).reshape(len(acc.reward_rows), -1)
        per_choice = table_r[np.concatenate(acc.opener_reward)]
        action_rewards = {r: per_choice[:, i].copy() for i, r in enumerate(h.reward_models)}
    try:
        return MDP.from_arrays(
            row_starts, indptr, succ, prob, actions=action_idx, action_names=list(actions),
            labels=label_states, initial_states=init, state_names=state_names,
            state_rewards=rewards, action_rewards=action_rewards, kind=h.kind,
            deadlocks=deadlocks,
        )
    except ModelError as err:
        raise _located(err, src, state_line, choice_line) from None


def _state_lines(L: _Lines, S: np.ndarray, h: _Header, src: str, base: int, first: int = 0
                 ) -> tuple[dict[str, np.ndarray], np.ndarray | None, np.ndarray]:
    """Labels and state rewards of the state lines ``S``, states ``first, first + 1, ...``.

    The state numbers are checked in bulk; the rest of each line (rewards,
    labels) is parsed once per distinct text, since few distinct ones occur.
    Returns the label masks over these states, their reward table (None if none
    of them has rewards) and the mask of the states without rewards.
    """
    n = len(S)
    buf, lo, hi = L.compact(L.lead[S] + 5, L.end[S])
    inside = buf > _SPACE
    ts, te = _tokens(inside)
    first_tok, n_tok = _per_line(ts, lo, int(hi[-1]))
    has = n_tok > 0
    values, is_int, _ = _numbers(buf, ts[first_tok[has]], te[first_tok[has]])
    want = np.arange(first, first + n)[has]
    wrong = ~has.copy()
    wrong[has] = ~is_int | (values != want)
    if wrong.any():
        k = int(np.argmax(wrong))
        got = L.text(int(S[k])).split()
        raise FormatError(f"state number {(got[1] if len(got) > 1 else 'missing')!r} out of order "
                          f"(expected 'state {first + k}')", source=src, line=base + int(S[k]))
    rest_lo = np.where(n_tok > 1, ts[np.minimum(first_tok + 1, len(ts) - 1)], hi)
    texts = _joined(buf, rest_lo, hi).split("\n")[:-1]
    distinct = dict.fromkeys(texts)
    for j, t in enumerate(distinct):
        distinct[t] = j
    inv = np.fromiter(map(distinct.__getitem__, texts), dtype=np.int64, count=n)
    label_rows: dict[str, list[int]] = {}
    rew_rows: list[list[float] | None] = []
    for j, rest in enumerate(distinct):
        rest = rest.strip()
        row = None
        if rest.startswith("["):
            line = base + int(S[int(np.argmax(inv == j))])
            close = rest.find("]")
            if close < 0:
                raise FormatError("unclosed state reward bracket (expected '[r1, r2, ...]')",
                                  source=src, line=line)
            vals = [v.strip() for v in rest[1:close].split(",")]
            if len(vals) != len(h.reward_models):
                raise FormatError(
                    f"{len(vals)} state reward(s) for {len(h.reward_models)} reward model(s) "
                    "(expected one per name in @reward_models)", source=src, line=line)
            try:
                row = [_scalar(v) for v in vals]
            except (ValueError, ZeroDivisionError):
                raise FormatError(f"state reward {rest[:close + 1]!r} is not a list of numbers",
                                  source=src, line=line) from None
            rest = rest[close + 1:]
        rew_rows.append(row)
        if '"' in rest:
            labels = [m.group(1) if m.group(1) is not None else m.group(2)
                      for m in _LABEL_TOKEN.finditer(rest)]
        else:
            labels = rest.split()
        for lab in labels:
            label_rows.setdefault(lab, []).append(j)
    masks = {lab: np.isin(inv, rows) for lab, rows in label_rows.items()}
    missing = np.array([r is None for r in rew_rows])
    rewards = None
    if not missing.all():
        k = len(h.reward_models)
        table = np.array([r if r is not None else [0.0] * k for r in rew_rows],
                         dtype=np.float64).reshape(len(rew_rows), k)
        rewards = table[inv]
    return masks, rewards, missing[inv]


def _check_transitions(succ: np.ndarray, prob: np.ndarray, n: int, lines: np.ndarray,
                       base: int, src: str) -> None:
    """FormatError at the first transition with a bad successor or probability."""
    bad = np.flatnonzero((succ < 0) | (succ >= n))
    if len(bad):
        t = int(bad[0])
        raise FormatError(f"successor {int(succ[t])} out of range (expected a state 0..{n - 1})",
                          source=src, line=base + int(lines[t]))
    bad = np.flatnonzero(~np.isfinite(prob) | (prob < 0) | (prob > 1))
    if len(bad):
        t = int(bad[0])
        raise FormatError(f"probability {float(prob[t])!r} (expected a finite number in [0, 1])",
                          source=src, line=base + int(lines[t]))


def _per_line(positions: np.ndarray, lo: np.ndarray, hi_last: int) -> tuple[np.ndarray, np.ndarray]:
    """For sorted *positions* inside the sorted line spans starting at *lo*:
    the index of each line's first position and the count per line."""
    first = np.searchsorted(positions, lo)
    count = np.empty_like(first)
    count[:-1] = first[1:] - first[:-1]
    count[-1] = np.searchsorted(positions, hi_last) - first[-1]
    return first, count


def _group_spans(buf: np.ndarray, a: np.ndarray, b: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray] | None:
    """Group the byte spans ``buf[a[k]:b[k]]`` by their text, vectorised.

    Returns ``(rep, inv)``: span ``k`` has the text of span ``rep[inv[k]]``, and the
    ``rep`` spans are distinct; None when a span is longer than
    ``8 * _DEDUP_WORDS`` bytes. Each span is read as three 8-byte words (unaligned
    loads, masked to its length), hashed, and the grouping is checked word by word.
    """
    n = len(a)
    lens = b - a
    if n == 0 or int(lens.max()) > 8 * _DEDUP_WORDS:
        return None
    # every 8-byte window of the buffer, as a little-endian word (unaligned view)
    padded = np.concatenate([buf, np.zeros(8 * _DEDUP_WORDS, dtype=np.uint8)])
    words = np.ndarray((len(padded) - 7,), dtype="<u8", buffer=padded, strides=(1,))
    key = np.empty((n, _DEDUP_WORDS), dtype=np.uint64)
    for j in range(_DEDUP_WORDS):
        keep = np.clip(lens - 8 * j, 0, 8).astype(np.uint64)  # bytes of the span in word j
        mask = np.where(keep == 8, np.uint64(2 ** 64 - 1),
                        (np.uint64(1) << (np.uint64(8) * keep)) - np.uint64(1))
        key[:, j] = words[a + 8 * j] & mask
    h = key[:, 0] ^ (key[:, 1] * np.uint64(0x9E3779B97F4A7C15)) \
        ^ (key[:, 2] * np.uint64(0xC2B2AE3D27D4EB4F)) ^ lens.astype(np.uint64)
    _, rep, inv = np.unique(h, return_index=True, return_inverse=True)
    inv = inv.ravel()
    if not np.array_equal(key, key[rep[inv]]):
        return None  # a hash collision: no grouping
    return rep, inv


def _fallback_numbers(buf: np.ndarray, ts: np.ndarray, te: np.ndarray) -> np.ndarray | None:
    """float() of the tokens in bulk (C speed); None if any token is not a number.

    Tokens are grouped by their text first (:func:`_group_spans`), so that every
    distinct text is converted once.
    """
    n = len(ts)
    groups = _group_spans(buf, ts, te) if n > 64 else None
    if groups is not None and len(groups[0]) <= n // 2:
        rep, inv = groups
        conv = _fallback_numbers(buf, ts[rep], te[rep])
        return None if conv is None else conv[inv]
    raw = bytes(buf)
    toks = [raw[a:b] for a, b in zip(ts.tolist(), te.tolist())]
    try:
        return np.array(toks).astype(np.float64)
    except ValueError:
        return None


_P10_INT = 10 ** np.arange(19, dtype=np.int64)


def _skip_blanks(buf: np.ndarray, pos: np.ndarray, step: int, stop: np.ndarray,
                 cr: bool = False) -> np.ndarray | None:
    """*pos* moved by *step* (+1 or -1) over blanks (``buf[pos]``, or ``buf[pos - 1]`` for
    -1) while not at *stop*; None after 8 steps (left to the general parser)."""
    pos = pos.copy()
    off = 0 if step > 0 else -1
    for _ in range(8):
        c = buf[pos + off]
        blank = (c == _SPACE) | (c == _TAB)
        if cr:
            blank |= c == _CR
        blank &= pos != stop
        if not blank.any():
            return pos
        pos += step * blank
    return None


def _digits_right_aligned(buf: np.ndarray, a: np.ndarray, b: np.ndarray, decimal: bool
                          ) -> tuple[np.ndarray, np.ndarray]:
    """The numbers ``buf[a[k]:b[k]]``, read from the right, one column of all tokens at a time.

    Integers (*decimal* False) or plain decimals (digits with at most one ``.``), of
    1..18 digits; returns ``(values, ok)``, ``ok`` False where a token is anything else.
    A decimal's mantissa and power of ten are exact doubles, so the one division rounds
    correctly, as ``float()`` does.
    """
    width = b - a
    n = len(a)
    ok = (width >= 1) & (width <= _MAX_FAST_DIGITS + int(decimal))
    mant = np.zeros(n, dtype=np.int64)
    k = np.zeros(n, dtype=np.int64)           # digits read so far
    n_dec = np.zeros(n, dtype=np.int64)       # digits right of the dot
    n_dot = np.zeros(n, dtype=np.int64)
    w_max = int(width.max(initial=0)) if ok.any() else 0
    for j in range(min(w_max, _MAX_FAST_DIGITS + 1)):
        valid = width > j
        c = buf[np.maximum(b - 1 - j, 0)]
        d = c - np.uint8(48)                  # wraps around for bytes below '0'
        digit = (d < 10) & valid
        if decimal:
            dot = (c == _DOT) & valid
            ok &= digit | dot | ~valid
            n_dec = np.where(dot, k, n_dec)
            n_dot += dot
        else:
            ok &= digit | ~valid
        mant += np.where(digit, d.astype(np.int64) * _P10_INT[np.minimum(k, 18)], 0)
        k += digit
    ok &= (k >= 1) & (k <= _MAX_FAST_DIGITS) & (n_dot <= 1) & (mant <= _EXACT_LIMIT)
    if not decimal:
        return mant, ok
    return mant.astype(np.float64) / _P10[np.where(n_dot > 0, n_dec, 0)], ok


def _numbers_by_width(buf: np.ndarray, a: np.ndarray, b: np.ndarray, decimal: bool
                      ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_digits_right_aligned`, faster on the usual files: tokens are taken by width,
    and a width whose tokens all have their dot (if any) in the same column is read
    left to right with no masks (``mant = 10 mant + digit`` per column); other widths go
    to :func:`_digits_right_aligned`. The same values, bit for bit.
    """
    width = b - a
    n = len(a)
    values = np.empty(n, dtype=np.int64 if not decimal else np.float64)
    ok = np.zeros(n, dtype=bool)
    counts = np.bincount(width, minlength=1) if n else np.zeros(1, dtype=np.int64)
    widths = np.flatnonzero(counts)
    for w in widths.tolist():
        g = np.flatnonzero(width == w) if len(widths) > 1 else np.arange(n)
        start = a[g]
        mant = np.zeros(len(g), dtype=np.int64)
        dot_col, digits, uniform = -1, 0, 0 < w <= _MAX_FAST_DIGITS + int(decimal)
        for j in range(w if uniform else 0):
            c = buf[start + j]
            d = c - np.uint8(48)          # wraps around for bytes below '0'
            if bool((d < 10).all()):
                mant = mant * 10 + d
                digits += 1
                continue
            if decimal and dot_col < 0 and bool((c == _DOT).all()):
                dot_col = j
                continue
            uniform = False
            break
        if uniform and 1 <= digits <= _MAX_FAST_DIGITS and bool((mant <= _EXACT_LIMIT).all()):
            if decimal:
                values[g] = mant.astype(np.float64) / _P10[w - 1 - dot_col if dot_col >= 0 else 0]
            else:
                values[g] = mant
            ok[g] = True
        else:
            values[g], ok[g] = _digits_right_aligned(buf, start, b[g], decimal)
    return values, ok


def _fast_transitions(L: _Lines, T: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Successors and probabilities of the transition lines ``T`` when every one is
    ``SUCC : DECIMAL`` (blanks optional) and the block has no other ':'; else None.

    Works on the block's buffer in place: no copy of the lines, no tokenisation.
    """
    buf = L.buf
    lead, end = L.lead[T], L.end[T]
    colon = np.flatnonzero(buf == _COLON)
    # as many colons as transition lines, the k-th inside line k: exactly one per line
    if len(colon) != len(T) or not (np.all(colon > lead) and np.all(colon < end)):
        return None
    s_end = _skip_blanks(buf, colon, -1, lead)
    p_start = _skip_blanks(buf, colon + 1, 1, end)
    p_end = _skip_blanks(buf, end, -1, colon + 1, cr=True)
    if s_end is None or p_start is None or p_end is None:
        return None
    succ, ok_s = _numbers_by_width(buf, lead, s_end, decimal=False)
    if not ok_s.all():
        return None
    prob, ok_p = _numbers_by_width(buf, p_start, p_end, decimal=True)
    if not ok_p.all():
        # long mantissas (17-digit round-trip decimals), exponents: float() in bulk;
        # fractions and malformed numbers: the general parser
        bad = np.flatnonzero(~ok_p)
        conv = _fallback_numbers(buf, p_start[bad], p_end[bad])
        if conv is None:
            return None
        prob[bad] = conv
    return succ, prob


def _parse_transitions(L: _Lines, T: np.ndarray, src: str, base: int
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Successors and probabilities of the transition lines ``T``, vectorised.

    A line is ``SUCC : NUM`` or ``SUCC : NUM/DEN`` (blanks optional). Plain decimals
    take :func:`_fast_transitions`; anything else (fractions, exponents, errors) the
    general tokenising parser below.
    """
    fast = _fast_transitions(L, T)
    if fast is not None:
        return fast
    buf, lo, hi = L.compact(L.lead[T], L.end[T])
    inside = _TOKEN_BYTE[buf]
    ts, te = _tokens(inside)
    nT = len(T)
    first = np.searchsorted(ts, lo)
    n_tok = np.empty(nT, dtype=np.int64)
    n_tok[:-1] = first[1:] - first[:-1]
    n_tok[-1] = len(ts) - first[-1]
    cpos = np.flatnonzero(buf == _COLON)
    is_den = buf[ts - 1] == _SLASH
    n_den = np.zeros(nT, dtype=np.int64)
    three = np.flatnonzero(n_tok == 3)
    n_den[three] = is_den[first[three] + 2]
    good = (n_tok == 2 + n_den) & ~is_den[np.minimum(first + 1, len(ts) - 1)]
    if len(cpos) == nT:   # then one colon per line iff the i-th colon lies in line i
        good &= (lo <= cpos) & (cpos < hi)
        good &= (te[first] <= cpos) & (cpos < ts[np.minimum(first + 1, len(ts) - 1)])
    else:
        cfirst = np.searchsorted(cpos, lo)
        n_colon = np.diff(np.append(cfirst, len(cpos)))
        good &= n_colon == 1
    if good.all() and np.count_nonzero(buf == _SLASH) != int(n_den.sum()):
        # a stray '/' (not directly before a denominator)
        slash_line = np.searchsorted(lo, np.flatnonzero(buf == _SLASH), side="right") - 1
        per = np.bincount(slash_line, minlength=nT)
        good &= per == n_den
    if not good.all():
        i = int(np.argmax(~good))
        _explain_transition(L.text(int(T[i])), src, base + int(T[i]))
    values, is_int, ok = _numbers(buf, ts, te)
    bad_succ = ~is_int[first]
    if bad_succ.any():
        i = int(np.argmax(bad_succ))
        _explain_transition(L.text(int(T[i])), src, base + int(T[i]))
    succ = values[first].astype(np.int64)
    p_tok = first + 1
    prob = values[p_tok]
    ok_p = ok[p_tok]
    with_den = n_den == 1
    if with_den.any():
        den_tok = first[with_den] + 2
        num, den = values[p_tok[with_den]], values[den_tok]
        exact = is_int[p_tok[with_den]] & is_int[den_tok] & (den > 0)
        prob[with_den] = num / np.where(exact, den, 1.0)
        ok_p[with_den] = exact
    slow = np.flatnonzero(~ok_p)
    if len(slow):
        # exponents, signs, NaN, long mantissas, odd fractions: convert by float()/Fraction
        plain = slow[~with_den[slow]]
        conv = _fallback_numbers(buf, ts[p_tok[plain]], te[p_tok[plain]]) if len(plain) else None
        if conv is not None:
            prob[plain] = conv
            slow = slow[with_den[slow]]
        for j in slow.tolist():
            text = L.text(int(T[j]))
            token = text.partition(":")[2].strip()
            try:
                prob[j] = _scalar(token)
            except (ValueError, ZeroDivisionError):
                raise FormatError(f"probability {token!r} is not a number (expected a decimal "
                                  "or a fraction a/b)", source=src, line=base + int(T[j])) from None
    return succ, prob


def _explain_transition(text: str, src: str, line: int) -> None:
    """Raise the FormatError that says what is wrong with transition line *text*."""
    t = text.strip()
    succ, colon, p = t.partition(":")
    expected = "(expected 'SUCC : PROB' with a state number and a probability)"
    if not colon:
        raise FormatError(f"transition {t[:40]!r} has no ':' {expected}", source=src, line=line)
    succ, p = succ.strip(), p.strip()
    if not succ.isdigit():
        raise FormatError(f"successor {succ!r} is not a state number {expected}",
                          source=src, line=line)
    if not p:
        raise FormatError(f"transition {t!r} has no probability {expected}", source=src, line=line)
    try:
        _scalar(p)
    except (ValueError, ZeroDivisionError):
        raise FormatError(f"probability {p!r} is not a number (expected a decimal or a fraction "
                          "a/b)", source=src, line=line) from None
    raise FormatError(f"malformed transition {t[:40]!r} {expected}", source=src, line=line)


# ====================================================================== writer
_PLAIN_LABEL = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def _format_probs(prob: np.ndarray) -> list[str]:
    """Shortest round-trip text of each probability (``1`` for 1.0)."""
    uniq, inv = np.unique(prob, return_inverse=True)
    texts = []
    for v in uniq.tolist():
        r = repr(v)
        texts.append(r[:-2] if r.endswith(".0") else r)
    table = np.array(texts, dtype=object)
    return table[inv.ravel()].tolist()


def _label_text(lab: str) -> str:
    if '"' in lab or "\n" in lab:
        raise FormatError(f"label {lab!r} cannot be written to DRN (expected no quotes or newlines)")
    return lab if _PLAIN_LABEL.match(lab) else f'"{lab}"'


def _drn_lines(model: MDP) -> list[str]:
    labels = dict(model.labels)
    init = np.zeros(model.n_states, dtype=bool)
    init[model.initial_states] = True
    if "init" in labels and not np.array_equal(labels["init"], init):
        raise FormatError("label 'init' does not mark exactly the initial states; DRN uses it "
                          "for the initial states (expected 'init' only on state(s) "
                          f"{model.initial_states[:5].tolist()})")
    if model.initial != model.initial_states.min():
        raise FormatError(f"the first initial state {model.initial} is not the lowest "
                          f"({int(model.initial_states.min())}); DRN keeps no order of initial states")
    labels["init"] = init
    for a in model.action_names:
        if not a or any(c.isspace() for c in a) or "[" in a:
            raise FormatError(f"action name {a!r} cannot be written to DRN "
                              "(expected a non-empty name without blanks or '[')")
    for r in set(model.state_rewards) | set(model.action_rewards):
        if not r or any(c.isspace() for c in r):
            raise FormatError(f"reward model name {r!r} cannot be written to DRN "
                              "(expected a name without blanks)")
    names = sorted(labels)
    texts = [_label_text(x) for x in names]
    # labels of each state, in sorted label order
    per_state: list[list[str]] = [[] for _ in range(model.n_states)]
    for text, lab in zip(texts, names):
        for s in np.flatnonzero(labels[lab]).tolist():
            per_state[s].append(text)
    rew_names = list(model.state_rewards) + [r for r in model.action_rewards
                                             if r not in model.state_rewards]
    rew_text = act_rew_text = None
    if rew_names:   # each reward model has a state part and an action part (0 where absent)
        zeros_s, zeros_c = np.zeros(model.n_states), np.zeros(model.n_choices)
        cols = np.column_stack([model.state_rewards.get(r, zeros_s) for r in rew_names])
        rew_text = ["[" + ", ".join(_format_probs(row)) + "]" for row in cols]
        if model.action_rewards:
            cols = np.column_stack([model.action_rewards.get(r, zeros_c) for r in rew_names])
            act_rew_text = [" [" + ", ".join(_format_probs(row)) + "]" for row in cols]
    out = [
        "// Exported by ltlmdp",
        f"@type: {'DTMC' if model.kind == 'dtmc' else 'MDP'}",
        "@value_type: double",
        "@parameters",
        "",
        "@reward_models",
        " ".join(rew_names),
        "@nr_states",
        str(model.n_states),
        "@nr_choices",
        str(model.n_choices),
        "@model",
    ]
    trans = [f"\t\t{s} : {p}" for s, p in zip(model.succ.tolist(), _format_probs(model.prob))]
    acts = ["\taction " + a for a in model.choice_names()]
    rs = model.row_starts.tolist()
    ip = model.indptr.tolist()
    sn = model.state_names
    if sn is None and model.valuations is not None:   # as Storm writes them: [b & !c & x=1]
        sn = [model.valuations.text(s, "\t& ") for s in range(model.n_states)]
    if act_rew_text is not None:
        acts = [a + r for a, r in zip(acts, act_rew_text)]
    for s in range(model.n_states):
        head = f"state {s}"
        if rew_text is not None:
            head += " " + rew_text[s]
        if per_state[s]:
            head += " " + " ".join(per_state[s])
        out.append(head)
        if sn is not None and sn[s]:
            if "\n" in sn[s]:
                raise FormatError(f"state name {sn[s]!r} of state {s} contains a newline")
            out.append("//" + sn[s])
        for c in range(rs[s], rs[s + 1]):
            out.append(acts[c])
            out.extend(trans[ip[c]: ip[c + 1]])
    return out


def write_drn(model: MDP, path: str | os.PathLike[str]) -> None:
    """Write *model* in Storm's DRN format (gzip-compressed if *path* ends in ``.gz``).

    Probabilities are written as the shortest decimal that reads back as the same
    double (``repr``: ``0.2`` for the double nearest to 1/5, but
    ``0.19999999999999996`` for ``1 - 0.8``), so reading the file back, with this
    reader or Storm's, gives the same arrays. (Fractions such as ``1/3`` are not
    written: a model holds doubles, and Storm's double reader rounds ``a/b`` off
    by one unit in the last place in some cases, e.g. ``2395/3406``.) The label ``init`` is written
    on the initial state (a model whose own ``init`` label marks other states is
    rejected). State names become the ``//`` comment after each state line.
    A label that no state carries cannot be expressed in DRN and is lost.
    The file is written to a temporary file and renamed into place.

    Raises
    ------
    FormatError
        If a label, action or reward name cannot be written in DRN.
    """
    text = "\n".join(_drn_lines(model)) + "\n"
    data = text.encode("utf-8")
    with atomic_output(path, "wb") as fh:
        if str(path).endswith(".gz"):
            with gzip.GzipFile(fileobj=fh, mode="wb", mtime=0) as gz:
                gz.write(data)
        else:
            fh.write(data)
