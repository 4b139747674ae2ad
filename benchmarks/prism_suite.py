"""PRISM's own verification tests against ``ltlmdp check --props``: ``python -m benchmarks prism-tests``.

``tests/data/prism-tests/`` holds PRISM's test models and property files;
each property is preceded by ``// RESULT: value`` (a number, a fraction, ``true``,
``false`` or ``Error...``), some by ``// RESULT (c=v): value`` for a value of an
undefined constant ``c``. Each property file is checked with
``ltlmdp check MODEL --props FILE --json`` (``--fair`` when its ``.args`` file runs
PRISM with ``-fair``; once per constant value a RESULT names), in this process, and
every property's result is compared with its RESULT (``Infinity`` is the value
``--json`` writes as ``"Infinity"``):

- *passed*: the same number (within 1e-6), the same truth value, or an error where
  PRISM expects one;
- *not supported*: ltlmdp reports a construct it does not implement (``E``/``A``,
  multi-objective queries, and, without :mod:`checker.longrun`, long-run averages);
- *wrong*: anything else (a different value, an error where PRISM has a value, a
  value where PRISM has an error).

A property whose RESULTs depend on a constant (``close_bounds``: PRISM's floating-point
engine cannot decide a bound its exact engine decides) passes when it matches the
RESULT of some value. Prints one row per folder.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import re
import sys
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from benchmarks.instances import SHARED

__all__ = ["SUITE", "Outcome", "expected_results", "run_file", "run_suite", "table", "main"]

SUITE = SHARED / "prism-tests"
TOLERANCE = 1e-6
_RESULT = re.compile(r"//\s*RESULT\s*(?:\(([^)]*)\))?\s*:\s*(.*)$")


@dataclass
class Expected:
    """A RESULT: ``kind`` is ``"number"``, ``"bool"`` or ``"error"``; *when* the constant
    values it is for (empty: all)."""

    kind: str
    value: Any
    text: str
    when: dict[str, str] = field(default_factory=dict)


@dataclass
class Outcome:
    folder: str
    file: str
    line: int
    text: str
    verdict: str          # "passed", "not supported", "wrong"
    expected: str
    got: str


def _parse_expected(text: str) -> tuple[str, Any]:
    t = text.strip()
    if t.lower().startswith("error"):
        return "error", t
    word = t.split()[0] if t.split() else ""
    if word in ("true", "false"):
        return "bool", word == "true"
    if word in ("Infinity", "-Infinity"):
        return "number", math.inf if word == "Infinity" else -math.inf
    try:
        return "number", float(Fraction(word))
    except (ValueError, ZeroDivisionError):
        return "unknown", t


def expected_results(props_text: str, property_lines: list[int]) -> list[list[Expected]]:
    """The RESULTs of each property (given the 1-based line where each starts): the
    RESULT comments between the previous property and this one."""
    lines = props_text.split("\n")
    out: list[list[Expected]] = []
    prev = 0
    for start in property_lines:
        found = []
        for ln in range(prev, start - 1):
            m = _RESULT.search(lines[ln])
            if m:
                when = {}
                if m.group(1):
                    for item in m.group(1).split(","):
                        k, _, v = item.partition("=")
                        when[k.strip()] = v.strip()
                kind, value = _parse_expected(m.group(2))
                found.append(Expected(kind, value, m.group(2).strip(), when))
        out.append(found)
        prev = start
    return out


def _model_of(props: Path) -> Path:
    """The model of a property file: ``m.nm.props``, ``m.nm.fair.props``,
    ``m.nm.reach.props`` ... are of ``m.nm``."""
    name = props.name[: -len(".props")]
    while not props.with_name(name).exists() and name.count(".") > 1:
        name = name.rsplit(".", 1)[0]
    return props.with_name(name)


def _fair(props: Path) -> bool:
    args = props.with_name(props.name + ".args")
    if not args.exists():
        return False
    return any(re.search(r"(^|\s)-fair(\s|$)", ln) for ln in args.read_text().splitlines()
               if not ln.lstrip().startswith("#"))


def _cli_json(argv: list[str]) -> tuple[int, dict | None, str]:
    from ltlmdp.cli import main as cli_main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli_main(argv)
    try:
        doc = json.loads(out.getvalue()) if out.getvalue().strip() else None
    except json.JSONDecodeError:
        doc = None
    return rc, doc, err.getvalue()


def _judge(exp: Expected, entry: dict) -> tuple[bool, str]:
    """(matches, what ltlmdp gave)."""
    if "error" in entry:
        got = f"error: {entry['error']}"
        return exp.kind == "error", got
    v = entry["value"]
    got = json.dumps(v)
    if exp.kind == "bool":
        return isinstance(v, bool) and v is exp.value, got
    if exp.kind == "number":
        if math.isinf(exp.value):   # --json writes an infinite value as "Infinity"
            return v == ("Infinity" if exp.value > 0 else "-Infinity"), got
        return (isinstance(v, (int, float)) and not isinstance(v, bool)
                and math.isfinite(v) and abs(v - exp.value) <= TOLERANCE), got
    return False, got


def run_file(props: Path, root: Path = SUITE) -> list[Outcome]:
    """Check one property file; one :class:`Outcome` per property."""
    from ltlmdp.prism.props import read_properties

    pfile = read_properties(props)
    text = props.read_text()
    exps = expected_results(text, [p.pos.line for p in pfile.properties])
    assignments: list[dict[str, str]] = []
    for es in exps:
        for e in es:
            if e.when and e.when not in assignments:
                assignments.append(e.when)
    if not assignments:
        assignments = [{}]
    folder = str(props.parent.relative_to(root)) if props.parent != root else "."
    model = _model_of(props)
    results: list[list[tuple[dict, dict]]] = [[] for _ in pfile.properties]
    for when in assignments:
        argv = ["check", str(model), "--props", str(props), "--json"]
        if when:
            argv += ["--const", ",".join(f"{k}={v}" for k, v in when.items())]
        if _fair(props):
            argv.append("--fair")
        rc, doc, err = _cli_json(argv)
        if doc is None:
            raise AssertionError(f"{props}: ltlmdp check gave no JSON (exit {rc}): {err.strip()}")
        entries = doc["properties"]
        assert len(entries) == len(pfile.properties), (props, len(entries))
        for k, entry in enumerate(entries):
            results[k].append((when, entry))
    outcomes = []
    for prop, es, runs in zip(pfile.properties, exps, results):
        line = prop.pos.line if prop.pos else 0
        if not es:
            continue      # no RESULT: PRISM runs it only to see it does not fail
        verdict, got_text, exp_text = "wrong", "", " / ".join(
            (f"({','.join(f'{k}={v}' for k, v in e.when.items())}) " if e.when else "") + e.text
            for e in es)
        for when, entry in runs:
            applicable = [e for e in es if not e.when or e.when == when]
            if "error" in entry and entry.get("not_supported"):
                verdict, got_text = "not supported", f"error: {entry['error']}"
                break
            for e in applicable:
                ok, got_text = _judge(e, entry)
                if ok:
                    verdict = "passed"
                    break
            if verdict == "passed":
                break
        outcomes.append(Outcome(folder, props.name, line, prop.text, verdict, exp_text, got_text))
    return outcomes


def run_suite(root: Path = SUITE) -> list[Outcome]:
    """Every property file below *root*."""
    out: list[Outcome] = []
    for props in sorted(root.rglob("*.props")):
        out.extend(run_file(props, root))
    return out


def table(outcomes: list[Outcome]) -> str:
    """A Markdown table: one row per folder, passed / not supported / wrong, and a total."""
    folders: dict[str, dict[str, int]] = {}
    for o in outcomes:
        row = folders.setdefault(o.folder, {"passed": 0, "not supported": 0, "wrong": 0})
        row[o.verdict] += 1
    lines = ["| folder | properties | passed | not supported | wrong |", "|---|---|---|---|---|"]
    tot = {"passed": 0, "not supported": 0, "wrong": 0}
    for name in sorted(folders):
        r = folders[name]
        for k in tot:
            tot[k] += r[k]
        lines.append(f"| `{name}` | {sum(r.values())} | {r['passed']} | {r['not supported']} | "
                     f"{r['wrong']} |")
    lines.append(f"| **all** | {sum(tot.values())} | {tot['passed']} | {tot['not supported']} | "
                 f"{tot['wrong']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks prism-tests", description=__doc__.split("\n")[0])
    ap.add_argument("--root", default=str(SUITE), help="the prism-tests folder")
    ap.add_argument("--verbose", action="store_true", help="one line per property")
    ap.add_argument("--out", default=None,
                    help="also write the table (prism-tests.md) and the run's commit and machine "
                         "to this folder, for `python -m benchmarks docs`")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.out is not None:
        from benchmarks.docs import save_run_info

        save_run_info(Path(args.out), ["prism-tests", *(argv if argv is not None else sys.argv[1:])])
    outcomes = run_suite(Path(args.root))
    for o in outcomes:
        if args.verbose or o.verdict != "passed":
            print(f"{o.verdict:>13}  {o.folder}/{o.file}:{o.line}  {o.text}  expected {o.expected}, "
                  f"got {o.got}", file=sys.stderr)
    text = table(outcomes)
    print(text, end="")
    if args.out is not None:
        (Path(args.out) / "prism-tests.md").write_text(text)
    print(f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return 1 if any(o.verdict == "wrong" for o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
