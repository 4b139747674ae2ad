"""One row per instance from a harness run: ``python -m benchmarks summary DIR``.

Reads ``DIR/results.json`` (written by ``python -m benchmarks run --out DIR``)
and prints a Markdown table with the whole-process wall times of every tool
side by side, the per-round ratio of ``ltlmdp check`` to Storm, peak memory,
whether the answers agree, and below it the headline ratios: ``ltlmdp check``
against Storm on the largest grids, and the discounted solve of
``ltlmdp synth pi`` against pymdptoolbox's policy iteration. The README's
benchmark table is this output.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

TOOLS = ("ltlmdp check", "storm", "storm exact", "ltlmdp synth pi", "ltlmdp synth vi",
         "ltlmdp synth lp", "pymdptoolbox pi")
HEADER = ("instance", "MDP states", "product states", "check (s)", "Storm (s)", "check / Storm",
          "Storm exact (s)", "synth pi (s)", "synth vi (s)", "synth lp (s)", "pymdptoolbox pi (s)",
          "check / Storm MB", "Pmax", "agrees")


def _num(v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return math.nan
    return f


def _time(row: dict | None) -> str:
    if row is None:
        return ""
    if row.get("error"):
        return "killed" if "time limit" in str(row["error"]) else "failed"
    t = _num(row.get("wall_median"))
    return "" if math.isnan(t) else (f"{t:.2f}" if t < 100 else f"{t:.0f}")


def _mb(row: dict | None) -> str:
    v = _num(None if row is None else row.get("max_rss_mb"))
    return "" if math.isnan(v) else f"{v:.0f}"


def summarize(rows: list[dict]) -> str:
    """The Markdown table and the headline lines for the rows of one run."""
    by: dict[str, dict[str, dict]] = {}
    order: list[str] = []
    for r in rows:
        if r["instance"] not in by:
            by[r["instance"]] = {}
            order.append(r["instance"])
        by[r["instance"]][r["tool"]] = r
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    for name in order:
        t = by[name]
        first = next(iter(t.values()))
        check, storm = t.get("ltlmdp check"), t.get("storm")
        ratio = _num(None if check is None else check.get("ratio_vs_storm"))
        answer = _num(None if check is None else check.get("answer"))
        agree = [r.get("agrees") for k, r in t.items() if k.startswith(("ltlmdp check", "storm"))
                 and r.get("agrees") is not None]
        lines.append("| " + " | ".join([
            name, f"{int(first['mdp_states']):,}", f"{int(first['product_states']):,}",
            _time(check), _time(storm), "" if math.isnan(ratio) else f"{ratio:.2f}",
            _time(t.get("storm exact")), _time(t.get("ltlmdp synth pi")),
            _time(t.get("ltlmdp synth vi")), _time(t.get("ltlmdp synth lp")),
            _time(t.get("pymdptoolbox pi")), f"{_mb(check)} / {_mb(storm)}" if storm else _mb(check),
            "" if math.isnan(answer) else f"{answer:.10g}",
            ("yes" if all(agree) else "NO") if agree else "",
        ]) + " |")
    notes = []
    for name in order:
        t = by[name]
        c = t.get("ltlmdp check")
        if name.startswith("grid-") and c is not None and c.get("ratio_vs_storm") is not None:
            notes.append(f"- {name}: ltlmdp check / Storm = {_num(c['ratio_vs_storm']):.2f} "
                         f"({_time(c)} s vs {_time(t.get('storm'))} s, peak {_mb(c)} MB vs "
                         f"{_mb(t.get('storm'))} MB)")
        p = t.get("pymdptoolbox pi")
        if p is not None and p.get("solve_ratio_pymdptoolbox_over_pi") is not None:
            notes.append(f"- {name}: pymdptoolbox's PI solve / ltlmdp synth pi's synthesize phase "
                         f"= {_num(p['solve_ratio_pymdptoolbox_over_pi']):.1f} "
                         f"(pymdptoolbox {_num(p.get('t_solve')):.3g} s in "
                         f"{_num(p.get('t_iterations')):.0f} iterations)")
    return "\n".join(lines) + "\n" + ("\n" + "\n".join(notes) + "\n" if notes else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks summary",
                                 description="one row per instance from a harness run")
    ap.add_argument("dir", help="the --out folder of `python -m benchmarks run`")
    args = ap.parse_args(argv)
    path = Path(args.dir) / "results.json"
    try:
        rows = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        print(f"benchmarks summary: {path}: {exc}", file=sys.stderr)
        return 2
    print(summarize(rows), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
