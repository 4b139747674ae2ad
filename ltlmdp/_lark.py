"""Lark parsers whose LALR tables ship beside their grammar (not part of the public API).

Building the tables of a grammar takes lark far longer than loading them (a large
part of every command's start-up otherwise), so each grammar ``NAME.lark`` of the package ships its tables as ``NAME.lark.bin``. The
file's first line records the grammar's SHA-256, the parser options and the lark
version; on any mismatch the parser is built from the grammar instead. After
editing a grammar, rewrite its tables with :func:`write_tables`, e.g.
``python -c "import ltlmdp.prism.parser as p; p.write_parser_tables()"``.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from importlib import resources
from typing import Any

import lark

from ltlmdp.util import atomic_output

__all__ = ["load_parser", "write_tables"]


def _grammar(package: str, grammar: str) -> str:
    return resources.files(package).joinpath(grammar).read_text(encoding="utf-8")


def _header(text: str, options: dict[str, Any]) -> bytes:
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    opts = hashlib.sha256(json.dumps(options, sort_keys=True).encode("utf-8")).hexdigest()[:16]
    return f"ltlmdp-lark-tables grammar={digest} options={opts} lark={lark.__version__}\n".encode("ascii")


def _build(text: str, options: dict[str, Any]) -> lark.Lark:
    return lark.Lark(text, parser="lalr", lexer="contextual", **options)


def load_parser(package: str, grammar: str, *, tables: str | None = None,
                transformer: Any = None, **options: Any) -> lark.Lark:
    """The LALR parser of *grammar* in *package*, from its shipped tables when they fit.

    *tables* names the tables file (default ``GRAMMAR.bin``), for a second parser of the
    same grammar with other options. With a *transformer* (a stateless
    :class:`lark.Transformer`), the parser applies its callbacks while it parses and
    returns their result: the same as transforming the tree, without building it (rule
    callbacks only; an exception of a callback propagates as it is, not as a
    :class:`lark.exceptions.VisitError`). The tables do not depend on it.
    """
    text = _grammar(package, grammar)
    build = dict(options, transformer=transformer) if transformer is not None else options
    try:
        data = resources.files(package).joinpath(tables or grammar + ".bin").read_bytes()
    except OSError:
        return _build(text, build)
    header = _header(text, options)
    if not data.startswith(header):
        return _build(text, build)
    try:
        if transformer is None:
            return lark.Lark.load(io.BytesIO(data[len(header):]))
        # Lark.load(f) is this with no options; _load takes the callbacks as an option
        return lark.Lark.__new__(lark.Lark)._load(io.BytesIO(data[len(header):]),
                                                  transformer=transformer)
    except Exception:  # tables from another lark release: build them instead
        return _build(text, build)


def write_tables(package: str, grammar: str, path: str | os.PathLike[str] | None = None, *,
                 tables: str | None = None, **options: Any) -> None:
    """Write the tables of *grammar* (default: beside it, as *tables* or ``GRAMMAR.bin``)
    for the installed lark."""
    text = _grammar(package, grammar)
    buf = io.BytesIO()
    _build(text, options).save(buf)
    if path is None:
        path = str(resources.files(package).joinpath(tables or grammar + ".bin"))
    with atomic_output(path, "wb") as fh:
        fh.write(_header(text, options) + buf.getvalue())
