"""QComp property checks against Storm: ``python -m benchmarks props [--quick] [--out DIR]``.

Each instance is a QComp model of ``tests/data/qcomp/`` (MDPs) or
``tests/data/qcomp-dtmc/`` (DTMCs) -- its PRISM file, its property file and the
constants of one ``open-parameter-values`` entry of its ``index.json`` -- and one of
its properties whose exact reference value ``index.json`` gives (computed by Storm in
exact mode; ``∞`` for an infinite one): the probabilistic-reachability properties of
the MDPs (:data:`FAMILIES`) and DTMCs (:data:`DTMC_FAMILIES`), and the expected rewards and steps of both sets
(:data:`REWARD_FAMILIES`, :data:`REWARD_KINDS`). Two tools check it, each as a whole
process, interleaved round by round:

- ``ltlmdp check MODEL --props FILE --property NAME --const ... --json``
- Storm through stormpy (:mod:`benchmarks.storm_props_runner`: parse, build the model
  for the property, check)

Per instance: the states each tool built (Storm stops exploring at states that
decide the property), the value of each against the reference (within 1e-6 for a
probability, exactly for a Boolean), the median wall time of each, the median of
the per-round ratios and peak memory. A probability must be within 1e-6 of the
reference, an expected reward within 1e-6 relative (an infinite one infinite: ltlmdp's
``--json`` writes ``"Infinity"``). Writes ``props.json``, ``props.csv`` and
``props.md`` to ``--out``; ``python -m benchmarks props-summary DIR`` prints the table
again.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from benchmarks.harness import interleave, paired_ratio, run_process, write_csv, write_markdown
from benchmarks.instances import SHARED, have_stormpy

PY = sys.executable
QCOMP = SHARED / "qcomp"
QCOMP_DTMC = SHARED / "qcomp-dtmc"
QCOMP_JANI = SHARED / "qcomp-jani"

#: the QComp MDP families of the issue
FAMILIES = ("consensus", "csma", "firewire_dl", "wlan", "wlan_dl", "zeroconf", "zeroconf_dl", "ij",
            "rabin", "pnueli-zuck", "philosophers-mdp")
#: the QComp DTMC families with probabilistic-reachability properties (in ``QCOMP_DTMC``)
DTMC_FAMILIES = ("brp", "crowds", "egl", "haddad-monmege", "leader_sync", "nand")
#: the QComp families in JANI (in ``QCOMP_JANI``; consensus and zeroconf also in ``QCOMP``)
JANI_FAMILIES = ("beb", "blocksworld", "echoring", "elevators", "exploding-blocksworld",
                 "rectangle-tireworld", "tireworld", "triangle-tireworld", "coupon", "consensus",
                 "zeroconf")
#: the families with expected rewards or steps (``index.json``'s types :data:`REWARD_KINDS`):
#: (set folder, family)
REWARD_FAMILIES = (("qcomp", "consensus"), ("qcomp", "csma"), ("qcomp", "eajs"),
                   ("qcomp", "firewire"), ("qcomp", "wlan"), ("qcomp", "resource-gathering"),
                   ("qcomp-dtmc", "egl"), ("qcomp-dtmc", "herman"),
                   ("qcomp-dtmc", "leader_sync"), ("qcomp-dtmc", "oscillators"),
                   ("qcomp-dtmc", "haddad-monmege"))
#: the reward kinds of index.json: expected reward (F), expected steps (T), step-bounded (C<=k)
REWARD_KINDS = ("exp-reward", "exp-steps", "exp-reward-step-bounded")
#: instances with more states than this (by index.json) are left out (a few 10^5 and a
#: little beyond, so that several reach 10^5)
MAX_STATES = 900_000
#: ... and the reward instances up to 10^6 states
MAX_REWARD_STATES = 1_000_000
#: the ones of --quick
QUICK_STATES = 20_000
TOLERANCE = 1e-6


@dataclass(frozen=True)
class PropInstance:
    family: str
    model: Path
    props: Path
    constants: str           # "K=2,N=4" (as --const takes it)
    prop: str                # the property's name
    reference: bool | Fraction | float   # float: only math.inf
    states: int              # Storm's count in index.json (cut at decided states)
    kind: str = "prob-reach"  # index.json's type of the property
    exact: bool = True       # the reference's note says it was computed exactly

    @property
    def name(self) -> str:
        return f"{self.model.stem}{' ' + self.constants if self.constants else ''}: {self.prop}"

    @property
    def is_reward(self) -> bool:
        return self.kind in REWARD_KINDS


#: integers of index.json with more digits than this are read from "approx" (Python's
#: int() refuses more than 4300 digits; a double carries the 17 that matter)
_DIGITS = 4000


def _value(v) -> bool | Fraction | float | None:
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.strip() in ("∞", "inf", "Infinity"):
        return math.inf
    if isinstance(v, str) and v.lstrip("-").isdigit() and len(v) <= _DIGITS:
        return Fraction(int(v))
    if isinstance(v, (int, float)):
        return Fraction(v)
    if isinstance(v, dict) and "num" in v and "den" in v:
        num, den = str(v["num"]), str(v["den"])
        if len(num) > _DIGITS or len(den) > _DIGITS:
            return Fraction(float(v["approx"])) if "approx" in v else None
        return Fraction(int(num), int(den))
    return None


def _index(path: Path) -> dict:
    """An index.json, its integers kept as text (see :data:`_DIGITS`)."""
    return json.loads(path.read_text(), parse_int=str)


def _const_text(values: list[dict]) -> str:
    def fmt(x):
        return ("true" if x else "false") if isinstance(x, bool) else str(x)
    return ",".join(f"{v['name']}={fmt(v['value'])}" for v in values)


def qcomp_instances(families=FAMILIES, max_states: int = MAX_STATES, root: Path = QCOMP, *,
                    kinds=("prob-reach",)) -> list[PropInstance]:
    """Every (instance, property of a type in *kinds*) with an exact reference value and
    at most *max_states* states (index.json's count), from each family's index.json
    below *root* (:data:`QCOMP` or :data:`QCOMP_DTMC`)."""
    out = []
    for fam in families:
        index = _index(root / fam / "index.json")
        wanted = {p["name"]: p["type"] for p in index["properties"] if p.get("type") in kinds}
        for f in index["files"]:
            originals = f.get("original-file", [])
            model = next((root / fam / o for o in originals
                          if o.endswith((".prism", ".nm", ".pm"))), None)
            props = next((root / fam / o for o in originals
                          if o.endswith((".props", ".prctl", ".pctl"))), None)
            if model is None or props is None or not model.exists() or not props.exists():
                continue
            for ov in f.get("open-parameter-values", []):
                counts = [int(s["number"]) for s in ov.get("states", []) if "number" in s]
                if not counts or min(counts) > max_states:
                    continue
                for r in ov.get("results", []):
                    ref = _value(r.get("value"))
                    if r.get("property") in wanted and ref is not None:
                        out.append(PropInstance(fam, model, props, _const_text(ov.get("values", [])),
                                                r["property"], ref, min(counts),
                                                wanted[r["property"]],
                                                "exact" in str(r.get("note", ""))))
    return out


@dataclass(frozen=True)
class JaniInstance:
    """A JANI file of ``QCOMP_JANI`` with the constants of one ``open-parameter-values``
    entry: Storm's state count (``index.json``'s) and the exact results it gives."""

    family: str
    model: Path
    constants: str
    states: int
    results: tuple[tuple[str, bool | Fraction], ...]    # (property, exact value)

    @property
    def name(self) -> str:
        return f"{self.model.stem}{' ' + self.constants if self.constants else ''}"


def jani_instances(families=JANI_FAMILIES, max_states: int = 10**6, root: Path | None = None
                   ) -> list[JaniInstance]:
    """Every instance of the JANI families whose file is present, with at most *max_states*
    states (index.json's count; the smallest where several tools report one)."""
    root = root or QCOMP_JANI
    out = []
    for fam in families:
        index = _index(root / fam / "index.json")
        for f in index["files"]:
            model = root / fam / f["file"]
            if not model.exists():
                continue
            for ov in f.get("open-parameter-values", []):
                counts = [int(s["number"]) for s in ov.get("states", []) if "number" in s]
                if not counts or min(counts) > max_states:
                    continue
                res = tuple((r["property"], _value(r.get("value"))) for r in ov.get("results", [])
                            if _value(r.get("value")) is not None)
                out.append(JaniInstance(fam, model, _const_text(ov.get("values", [])), min(counts),
                                        res))
    return out


#: the JANI files' property types beside probabilistic reachability (``--kind rewards``)
JANI_REWARD_KINDS = ("exp-reward", "prob-reach-reward-bounded")


def jani_prop_instances(max_states: int = MAX_STATES, kinds=("prob-reach",)) -> list[PropInstance]:
    """Every (JANI instance, property of a type in *kinds* with an exact reference) of
    :data:`QCOMP_JANI` with at most *max_states* states; the model is its own property file."""
    out = []
    for inst in jani_instances(max_states=max_states):
        index = _index(inst.model.parent / "index.json")
        wanted = {p["name"]: p["type"] for p in index["properties"] if p.get("type") in kinds}
        for prop, ref in inst.results:
            if prop in wanted:
                out.append(PropInstance(f"{inst.family} (jani)", inst.model, inst.model,
                                        inst.constants, prop, ref, inst.states, wanted[prop]))
    return out


def reward_instances(max_states: int = MAX_REWARD_STATES) -> list[PropInstance]:
    """Every expected-reward and expected-steps instance (:data:`REWARD_FAMILIES`) with at
    most *max_states* states."""
    out = []
    for folder, fam in REWARD_FAMILIES:
        out += qcomp_instances((fam,), max_states, SHARED / folder, kinds=REWARD_KINDS)
    return out


def _number(value) -> float | None:
    """A tool's number: ltlmdp's ``"Infinity"`` and Storm's inf are ``inf``."""
    if value in ("Infinity", math.inf):
        return math.inf
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)


def matches(value, reference, *, relative: bool = False) -> bool:
    """*value* (as a tool reports it) equals *reference* (exactly for a Boolean or an
    infinite value, within :data:`TOLERANCE` for a probability, within it relative for
    an expected reward)."""
    if isinstance(reference, bool):
        return isinstance(value, bool) and value is reference
    v = _number(value)
    if v is None:
        return False
    if math.isinf(reference):
        return v == reference
    if not math.isfinite(v):
        return False
    ref = float(reference)
    return abs(v - ref) <= TOLERANCE * (max(abs(ref), 1e-300) if relative else 1.0)


#: the tests' tolerance of ltlmdp against the exact reference (relative)
RELATIVE = 1e-9


def matches_relative(value, reference: bool | str) -> bool:
    """*value* within :data:`RELATIVE` of *reference* (a row's: a Boolean, a fraction's
    text or ``"inf"``), relatively (exactly for a Boolean) -- what
    ``tests/test_qcomp_props.py`` requires of a probability."""
    if isinstance(reference, bool):
        return value is reference
    if reference == "inf":
        return _number(value) == math.inf
    ref = Fraction(reference)
    v = _number(value)
    if v is None or not math.isfinite(v):
        return False
    return v == float(ref) or math.isclose(v, float(ref), rel_tol=RELATIVE, abs_tol=0.0)


def ltlmdp_command(inst: PropInstance) -> list[str]:
    cmd = [PY, "-m", "ltlmdp", "check", str(inst.model), "--props", str(inst.props),
           "--property", inst.prop, "--json"]
    if inst.constants:
        cmd += ["--const", inst.constants]
    return cmd


def storm_command(inst: PropInstance) -> list[str]:
    return [PY, "-m", "benchmarks.storm_props_runner", str(inst.model), str(inst.props),
            inst.constants, "--property", inst.prop]


def _parse(tool: str, run, prop: str):
    """(value, states) a tool printed, or (None, None)."""
    if run.returncode not in (0, 1):
        return None, None
    try:
        doc = run.json()
    except json.JSONDecodeError:
        return None, None
    if not isinstance(doc, dict):
        return None, None
    if tool == "ltlmdp":
        if not doc.get("properties"):   # (an error document: no answer)
            return None, None
        entry = doc["properties"][0]
        return entry.get("value"), doc.get("model", {}).get("states")
    return doc.get("values", {}).get(prop), doc.get("states")


COLUMNS = ["instance", "states ltlmdp / Storm", "reference", "ltlmdp", "Storm", "ltlmdp (s)",
           "Storm (s)", "ltlmdp / Storm", "MB ltlmdp / Storm"]


def _fmt_value(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "true" if v else "false"
    n = _number(v)
    if n is not None and math.isinf(n):
        return "∞"
    return f"{float(v):.10g}"


def _cells(rows: dict[str, dict]) -> dict:
    ours, storm = rows.get("ltlmdp"), rows.get("storm")
    ref = ours or storm
    out = {"instance": ref["instance"]}
    st = [f"{r['states']:,}" if r and r.get("states") else "" for r in (ours, storm)]
    out["states ltlmdp / Storm"] = " / ".join(st)
    out["reference"] = ref["reference_text"]
    for label, r in (("ltlmdp", ours), ("Storm", storm)):
        out[label] = "" if r is None else _fmt_value(r.get("value")) + ("" if r.get("correct") else " (WRONG)"
                                                                          if r.get("value") is not None else " (failed)")
    for label, r in (("ltlmdp (s)", ours), ("Storm (s)", storm)):
        out[label] = "" if r is None or math.isnan(r["wall_median"]) else f"{r['wall_median']:.2f}"
    ratio = ours.get("ratio_vs_storm", math.nan) if ours else math.nan
    out["ltlmdp / Storm"] = "" if math.isnan(ratio) else f"{ratio:.2f}"
    mb = [f"{r['max_rss_mb']:.0f}" if r and not math.isnan(r["max_rss_mb"]) else "" for r in (ours, storm)]
    out["MB ltlmdp / Storm"] = " / ".join(mb)
    return out


def summarize(rows: list[dict]) -> str:
    by: dict[str, dict[str, dict]] = {}
    for r in rows:
        by.setdefault(r["instance"], {})[r["tool"]] = r
    table = write_markdown([_cells(t) for t in by.values()], COLUMNS)
    notes = []
    ours = [t["ltlmdp"] for t in by.values() if "ltlmdp" in t]
    if ours:
        right = sum(1 for r in ours if r.get("correct"))
        close = sum(1 for r in ours if matches_relative(r.get("value"), r["reference"]))
        notes.append(f"- ltlmdp matches the exact reference on {right} of {len(ours)} instances "
                     f"(within {TOLERANCE:g}; within {RELATIVE:g} relative on {close})")
    storm = [t["storm"] for t in by.values() if "storm" in t]
    if storm:
        right = sum(1 for r in storm if r.get("correct"))
        notes.append(f"- Storm (default engine, floating point) within {TOLERANCE:g} of it on "
                     f"{right} of {len(storm)}")
    big = [(name, t["ltlmdp"].get("ratio_vs_storm", math.nan)) for name, t in by.items()
           if "ltlmdp" in t and (t["ltlmdp"].get("states") or 0) >= 100_000
           and not math.isnan(t["ltlmdp"].get("ratio_vs_storm", math.nan))]
    if big:
        slower = [n for n, r in big if r > 1]
        notes.append(f"- from 10^5 states up (ltlmdp's count): ltlmdp / Storm between "
                     f"{min(r for _, r in big):.2f} and {max(r for _, r in big):.2f} over {len(big)} "
                     f"instances, median {statistics.median(r for _, r in big):.2f}"
                     + (f"; slower on {len(slower)}: {', '.join(slower)}" if slower else
                        "; at or below Storm on every one"))
    return table + ("\n" + "\n".join(notes) + "\n" if notes else "")


def run(args: argparse.Namespace) -> int:
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    from benchmarks.docs import save_run_info

    save_run_info(out_dir)
    kind = getattr(args, "kind", "all")
    limit = QUICK_STATES if args.quick else MAX_STATES
    which = getattr(args, "set", "all")
    pool: list[PropInstance] = []
    if which != "jani":
        pool += ((qcomp_instances(max_states=limit) + qcomp_instances(DTMC_FAMILIES, limit, QCOMP_DTMC)
                  if kind in ("all", "reach") else [])
                 + (reward_instances(QUICK_STATES if args.quick else MAX_REWARD_STATES)
                    if kind in ("all", "rewards") else []))
    if which != "prism":
        pool += jani_prop_instances(limit, ("prob-reach",) * (kind in ("all", "reach"))
                                    + JANI_REWARD_KINDS * (kind in ("all", "rewards")))
    chosen = [i for i in pool if (not args.only or args.only in i.name)
              and i.states >= getattr(args, "min_states", 0)]
    rounds = args.rounds or (1 if args.quick else 2)
    rows: list[dict] = []
    t_start = time.perf_counter()
    for k, inst in enumerate(chosen):
        jobs = [("ltlmdp", lambda i=inst: run_process(ltlmdp_command(i), timeout=args.timeout))]
        if have_stormpy() and not args.no_storm:
            jobs.append(("storm", lambda i=inst: run_process(storm_command(i), timeout=args.timeout)))
        print(f"[{k + 1}/{len(chosen)}] {inst.name}", file=sys.stderr, flush=True)
        runs = interleave(jobs, rounds)
        for tool, rs in runs.items():
            ok = [r for r in rs if r.returncode in (0, 1)]
            value, states = next(((v, s) for v, s in (_parse(tool, r, inst.prop) for r in rs)
                                  if v is not None), (None, None))
            ref = inst.reference
            row = {"instance": inst.name, "tool": tool, "family": inst.family,
                   "model": str(inst.model), "props": str(inst.props), "constants": inst.constants,
                   "property": inst.prop, "kind": inst.kind,
                   "reference": ref if isinstance(ref, bool) else "inf" if ref == math.inf else str(ref),
                   "reference_text": _fmt_value(ref), "value": value, "states": states,
                   "index_states": inst.states,
                   "correct": value is not None and matches(value, ref, relative=inst.is_reward),
                   "wall_median": statistics.median(r.wall for r in ok) if ok else math.nan,
                   "max_rss_mb": max((r.max_rss_mb for r in ok), default=math.nan),
                   "runs": len(rs), "failed": len(rs) - len(ok), "walls": [r.wall for r in rs]}
            if tool == "ltlmdp" and "storm" in runs:
                row["ratio_vs_storm"] = paired_ratio(rs, runs["storm"], a_ok=(0, 1))
            if not ok:
                row["error"] = (rs[-1].stderr.strip().splitlines() or [f"exit {rs[-1].returncode}"])[-1][:200]
            rows.append(row)
        (out_dir / "props.json").write_text(json.dumps(rows, indent=1, default=str))
    write_csv(rows, out_dir / "props.csv")
    table = summarize(rows)
    (out_dir / "props.md").write_text(table)
    print(f"done in {time.perf_counter() - t_start:.0f} s; wrote {out_dir}/props.{{json,csv,md}}",
          file=sys.stderr)
    print(table, end="")
    return 0 if all(r["correct"] for r in rows if r["tool"] == "ltlmdp") else 1


def summary_main(directory: str) -> int:
    path = Path(directory) / "props.json"
    try:
        rows = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        print(f"benchmarks props-summary: {path}: {exc}", file=sys.stderr)
        return 2
    for r in rows:
        for k in ("wall_median", "max_rss_mb", "ratio_vs_storm"):
            if k in r and not isinstance(r[k], (int, float)):
                r[k] = float(r[k])
    print(summarize(rows), end="")
    return 0
