"""Model files: one reader and one writer per format, all giving :class:`~ltlmdp.mdp.MDP`.

- :func:`load_model` -- read a model, the format chosen by the file extension
- :func:`save_model` -- write a model, the format chosen by the file extension
- :func:`resolve_path` -- a path, with ``example:NAME`` resolved
- :func:`model_format` -- the format name of a path, from its extension
- :func:`example_path` -- the path of a model shipped in ``ltlmdp/examples``
- :func:`read_drn`, :func:`write_drn` -- Storm's DRN format (``.drn``, ``.drn.gz``)
- :func:`read_prism_explicit`, :func:`write_prism_explicit` -- PRISM's ``.tra``/``.lab``/``.sta``
- :func:`read_json`, :func:`write_json` -- ltlmdp's own JSON schema (``docs/formats.md``)
- PRISM-language models (``.prism``, ``.nm``, ``.pm``) are read by :func:`ltlmdp.prism.read_prism`,
  JANI models (``.jani``) by :func:`ltlmdp.jani.read_jani`

Extensions: ``.drn``, ``.drn.gz``, ``.tra`` (with ``.lab`` beside it, optional
``.sta``), ``.json`` and, for reading only, ``.prism``/``.nm``/``.pm`` and ``.jani``.
``load_model("example:NAME")`` loads a shipped example.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path
from collections.abc import Callable, Mapping
from typing import Any, Literal

from ltlmdp.errors import FormatError, InputFileNotFound
from ltlmdp.io.drn import read_drn, write_drn
from ltlmdp.io.json_model import read_json, write_json
from ltlmdp.io.prism_explicit import read_prism_explicit, write_prism_explicit
from ltlmdp.mdp import MDP
from ltlmdp.util import did_you_mean

__all__ = [
    "load_model", "save_model", "model_format", "resolve_path", "example_path", "example_names",
    "read_drn", "write_drn", "read_prism_explicit", "write_prism_explicit",
    "read_json", "write_json", "FORMATS", "WRITABLE", "LANGUAGES",
]

#: file extension -> format name
FORMATS = {".drn": "drn", ".drn.gz": "drn", ".tra": "prism-explicit", ".json": "json",
           ".prism": "prism", ".nm": "prism", ".pm": "prism", ".jani": "jani"}
#: formats of high-level models, built by their front end (constants, state limit, ...)
LANGUAGES = ("prism", "jani")
#: formats that :func:`save_model` writes
WRITABLE = ("drn", "prism-explicit", "json")
EXAMPLE_PREFIX = "example:"


def model_format(path: str | os.PathLike[str]) -> str:
    """The format name of *path* from its extension; FormatError if unknown."""
    name = Path(path).name.lower()
    for ext in sorted(FORMATS, key=len, reverse=True):
        if name.endswith(ext):
            return FORMATS[ext]
    suffix = "".join(Path(path).suffixes) or "(none)"
    raise FormatError(f"unknown model file extension {suffix!r} (expected "
                      f"{', '.join(FORMATS)})", source=str(path))


def example_names() -> list[str]:
    """Names of the shipped example models (``load_model("example:NAME")``)."""
    root = resources.files("ltlmdp") / "examples"
    out = set()
    for entry in root.iterdir():
        n = entry.name
        for ext in sorted(FORMATS, key=len, reverse=True):
            if n.endswith(ext):
                out.add(n[: -len(ext)])
                break
    return sorted(out)


def example_path(name: str, fmt: str = "drn") -> Path:
    """The path of shipped example *name* (e.g. ``"grid5x5"``) in format *fmt*.

    *name* may also be a file name with extension (``"grid5x5.json"``).

    Examples
    --------
    >>> example_path("grid5x5").name
    'grid5x5.drn'
    """
    root = resources.files("ltlmdp") / "examples"
    candidates = [name] if "." in name else [
        name + ext for ext, f in sorted(FORMATS.items(), key=lambda kv: kv[1] != fmt)]
    for c in candidates:
        p = root / c
        if p.is_file():
            return Path(str(p))
    names = example_names()
    raise InputFileNotFound(f"no shipped example {name!r}{did_you_mean(name, names)} "
                            f"(expected one of {', '.join(names)})",
                            source=EXAMPLE_PREFIX + name)


def resolve_path(path: str | os.PathLike[str]) -> Path:
    """*path* as a file path, with ``example:NAME`` replaced by the shipped example's path."""
    s = os.fspath(path)
    if isinstance(s, str) and s.startswith(EXAMPLE_PREFIX):
        return example_path(s[len(EXAMPLE_PREFIX):])
    return Path(s)


def load_model(path: str | os.PathLike[str], *,
               deadlocks: Literal["error", "selfloop"] | None = None,
               constants: Mapping[str, Any] | None = None,
               progress: Callable[[int, int], None] | None = None,
               state_limit: int | None = None,
               terminal: Callable[[Any], Any] | None = None, rewards: bool = True) -> MDP:
    """Read a model file, the format chosen by its extension.

    Parameters
    ----------
    path :
        ``.drn``, ``.drn.gz``, ``.tra`` (``.lab`` beside it, optional ``.sta``),
        ``.json``, a PRISM-language model (``.prism``, ``.nm``, ``.pm``) or a JANI model
        (``.jani``); or
        ``example:NAME`` for a shipped example.
    deadlocks :
        ``"error"`` or ``"selfloop"``, see :meth:`MDP.from_arrays`. Default: ``"error"``
        for explicit models, ``"selfloop"`` for PRISM-language ones (as PRISM and Storm).
    constants :
        Values of a PRISM-language model's undefined constants (``{"N": "6"}``);
        an error for the other formats.
    progress :
        For a PRISM-language model, called with (states explored, states found).
    state_limit :
        For a PRISM-language model, the largest number of reachable states built.
    terminal :
        For a PRISM-language model: see :func:`ltlmdp.prism.read_prism` (states not
        expanded); ignored for the other formats.
    rewards :
        For a PRISM-language model, False leaves its reward structures out (see
        :func:`ltlmdp.prism.read_prism`); the other formats keep the rewards they hold.

    Raises
    ------
    InputFileNotFound
        If the file (or a ``.tra``'s ``.lab``) does not exist.
    FormatError, ModelError
        For an unknown extension or malformed content (``FILE:LINE: message``).
    """
    p = resolve_path(path)
    if not p.exists():
        raise InputFileNotFound("no such file (expected a model file: "
                                f"{', '.join(FORMATS)})", source=str(path))
    fmt = model_format(p)
    if fmt in LANGUAGES:
        if fmt == "prism":
            from ltlmdp.prism import read_prism as read
        else:
            from ltlmdp.jani import read_jani as read
        return read(p, constants, deadlocks=deadlocks or "selfloop", name=str(path),
                    progress=progress, limit=state_limit, terminal=terminal, rewards=rewards)
    if constants:
        raise FormatError(f"constant values ({', '.join(constants)}) apply to PRISM-language "
                          "models only (.prism, .nm, .pm; and JANI models, .jani)", source=str(path))
    deadlocks = deadlocks or "error"
    if fmt == "drn":
        return read_drn(p, deadlocks=deadlocks, name=str(path))
    if fmt == "prism-explicit":
        return read_prism_explicit(p, deadlocks=deadlocks)
    return read_json(p, deadlocks=deadlocks)


def save_model(model: MDP, path: str | os.PathLike[str]) -> None:
    """Write *model*, the format chosen by the extension of *path* (see :func:`load_model`).

    Writers write a temporary file and rename it, so no partial file is left.
    """
    fmt = model_format(path)
    if fmt not in WRITABLE:
        raise FormatError("ltlmdp does not write PRISM-language or JANI models this way (expected an output "
                          f"file {', '.join(e for e, f in FORMATS.items() if f in WRITABLE)})",
                          source=str(path))
    if fmt == "drn":
        write_drn(model, path)
    elif fmt == "prism-explicit":
        write_prism_explicit(model, path)
    else:
        write_json(model, path)
