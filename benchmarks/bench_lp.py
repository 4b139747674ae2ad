"""The discounted LP against policy iteration on the same problem (issue 26):
``python -m benchmarks lp [--quick] [--rounds R] [--out DIR] [--only TEXT] [--timeout S]``.

Rows (each at gamma 0.9 and 0.99):

- ``dense-N``: random MDPs of N states, 4 actions per state, 5 successors per choice drawn
  uniformly from all states (:func:`checker.discounted.random_mdp`), random
  probabilities, a random state reward in [0, 1) per state;
- ``grid-N``: the paper's product, the N x N grid world (:func:`ltlmdp.models.gridworld.gridworld`)
  with ``GF A & GF B & G !C``, the reward ``W`` of its Rabin pair 0 (w_G = 500,
  w_B = -500, :func:`synth.rabin_reward.rabin_rewards`), as ``ltlmdp synth`` solves it.

Each solve runs in a process of its own (``--child``), the problem built before the clock
starts: ``solve_discounted(method="lp")`` as a user meets it (the LP built and solved by
the solver ``"auto"`` picks, its greedy policy polished by policy iteration, the answer
checked against it) and ``solve_discounted(method="pi")``. The two alternate round by
round; the table gives medians, the median of the per-round ratios LP / PI, the LP
phase alone (building and solving the LP; ``lp_seconds``), the solver call inside it
(``solver_seconds``), the solver ``"auto"`` took, the LP's raw value error before the
polish (relative to ``max|W| / (1 - gamma)``) and the largest difference of the final
values of the two methods (same scale). Writes ``lp.json`` and ``lp.md`` to the output folder.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

PY = sys.executable
GAMMAS = (0.9, 0.99)
DENSE = (1_000, 10_000, 30_000)
GRIDS = (30, 100, 200)
QUICK_DENSE = (1_000,)
QUICK_GRIDS = (30,)
GRID_SPEC = "GF A & GF B & G !C"

__all__ = ["problem", "main", "summarize"]


def problem(kind: str, n: int, seed: int = 0):
    """``(mdp, state rewards)`` of a row."""
    if kind == "dense":
        from checker.discounted import random_mdp

        m = random_mdp(n, 4, 5, rng=seed)
        return m, np.random.default_rng(seed + 1).random(n)
    if kind == "grid":
        from ltlmdp.automata.translate import translate
        from ltlmdp.models.gridworld import gridworld
        from ltlmdp.product import build_product
        from synth.rabin_reward import rabin_rewards

        prod = build_product(gridworld(n), translate(GRID_SPEC))
        return prod.mdp, rabin_rewards(prod, 0)
    raise ValueError(kind)


def _child(kind: str, n: int, gamma: float, method: str, values_out: str | None) -> int:
    from checker.discounted import solve_discounted

    m, w = problem(kind, n)
    t0 = time.perf_counter()
    r = solve_discounted(m, w, gamma, method=method)
    seconds = time.perf_counter() - t0
    scale = max(1.0, float(np.max(np.abs(w))) / (1.0 - gamma))
    lp = dict(r.extra.get("lp", {})) if method == "lp" else {}
    out = {"seconds": seconds, "status": r.status, "states": m.n_states, "choices": m.n_choices,
           "iterations": r.iterations, "solver": r.solver, "lp": lp,
           "lp_raw_error": (r.lp_value_gap / scale) if method == "lp" else None}
    if values_out:
        np.save(values_out, np.asarray(r.values))
    print(json.dumps(out))
    return 0


def _run(kind, n, gamma, method, timeout, values_out) -> dict:
    cmd = [PY, "-m", "benchmarks.bench_lp", "--child", kind, str(n), repr(gamma), method,
           "--values", values_out]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"over the {timeout:g} s limit"}
    if p.returncode != 0:
        return {"error": (p.stderr.strip().splitlines() or ["?"])[-1][:200]}
    return json.loads(p.stdout.strip().splitlines()[-1])


def bench(rows_spec, rounds: int, timeout: float, out_dir: Path, log) -> list[dict]:
    rows = []
    tmp = out_dir / "values"
    tmp.mkdir(parents=True, exist_ok=True)
    for kind, n, gamma in rows_spec:
        name = f"{kind}-{n}"
        runs: dict[str, list[dict]] = {"lp": [], "pi": []}
        skip_lp = False
        for k in range(rounds):
            for method in ("lp", "pi"):
                if method == "lp" and skip_lp:
                    continue
                log(f"{name} gamma={gamma} round {k + 1}/{rounds}: {method}")
                runs[method].append(_run(kind, n, gamma, method, timeout,
                                         str(tmp / f"{name}-{gamma}-{method}.npy")))
            skip_lp = "error" in runs["lp"][-1]  # (a timed-out LP is not run again)
        ok = {m: [r for r in rs if "error" not in r] for m, rs in runs.items()}
        row = {"instance": name, "kind": kind, "gamma": gamma, "rounds": rounds}
        if ok["pi"]:
            row["states"] = ok["pi"][0]["states"]
            row["choices"] = ok["pi"][0]["choices"]
            row["pi_seconds"] = statistics.median(r["seconds"] for r in ok["pi"])
        if ok["lp"]:
            last = ok["lp"][-1]
            row["lp_seconds"] = statistics.median(r["seconds"] for r in ok["lp"])
            row["lp_phase_seconds"] = statistics.median(r["lp"].get("seconds", math.nan)
                                                        for r in ok["lp"])
            row["solver_seconds"] = statistics.median(r["lp"].get("solver_seconds", math.nan)
                                                      for r in ok["lp"])
            row["solver"] = last["solver"]
            row["lp_raw_error"] = max(r["lp_raw_error"] for r in ok["lp"])
            row["lp_status"] = last["status"]
        pairs = [a["seconds"] / b["seconds"] for a, b in zip(runs["lp"], runs["pi"])
                 if "error" not in a and "error" not in b]
        if pairs:
            row["ratio_lp_pi"] = statistics.median(pairs)
        errs = [r["error"] for rs in runs.values() for r in rs if "error" in r]
        if errs:
            row["error"] = errs[0]
        if ok["lp"] and ok["pi"]:
            a = np.load(tmp / f"{name}-{gamma}-lp.npy")
            b = np.load(tmp / f"{name}-{gamma}-pi.npy")
            _, w = problem(kind, n)
            scale = max(1.0, float(np.max(np.abs(w))) / (1.0 - gamma))
            row["lp_pi_difference"] = float(np.max(np.abs(a - b))) / scale
        rows.append(row)
        (out_dir / "lp.json").write_text(json.dumps(rows, indent=1))
    return rows


def _fmt(x, spec="{:.3g}") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return spec.format(x)


def summarize(rows: list[dict]) -> str:
    head = ("| instance | gamma | states | choices | PI s | LP s | LP / PI | LP phase s | "
            "solver call s | solver | LP raw error | LP - PI |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        lines.append("| " + " | ".join([
            r["instance"], f"{r['gamma']:g}", _fmt(r.get("states"), "{:,}"),
            _fmt(r.get("choices"), "{:,}"), _fmt(r.get("pi_seconds")),
            _fmt(r.get("lp_seconds")) if "lp_seconds" in r else r.get("error", "-"),
            _fmt(r.get("ratio_lp_pi"), "{:.1f}"), _fmt(r.get("lp_phase_seconds")),
            _fmt(r.get("solver_seconds")), str(r.get("solver", "-")),
            _fmt(r.get("lp_raw_error"), "{:.1e}"), _fmt(r.get("lp_pi_difference"), "{:.1e}"),
        ]) + " |")
    within = [r for r in rows if "ratio_lp_pi" in r]
    met = [r for r in within if r["ratio_lp_pi"] <= 10.0]
    tail = (f"\n\nLP within 10x of PI on {len(met)} of {len(rows)} rows"
            + (f" (not on: {', '.join(r['instance'] + ' gamma ' + format(r['gamma'], 'g') for r in rows if r not in met)})"
               if len(met) < len(rows) else "") + ".\n")
    return head + "\n".join(lines) + tail


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks lp",
                                 description="The discounted LP against policy iteration.")
    ap.add_argument("--child", nargs=4, metavar=("KIND", "N", "GAMMA", "METHOD"),
                    help=argparse.SUPPRESS)
    ap.add_argument("--values", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="the smallest rows, one round")
    ap.add_argument("--rounds", type=int, default=0, help="interleaved rounds (default 3; 1 with --quick)")
    ap.add_argument("--out", default="bench-out", help="output folder (default: bench-out)")
    ap.add_argument("--only", default=None, help="only rows whose name contains this text")
    ap.add_argument("--timeout", type=float, default=600.0,
                    help="time limit of each solve in seconds (default 600)")
    args = ap.parse_args(argv)
    if args.child:
        kind, n, gamma, method = args.child
        return _child(kind, int(n), float(gamma), method, args.values)
    from benchmarks.docs import save_run_info

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    save_run_info(out)
    dense, grids = (QUICK_DENSE, QUICK_GRIDS) if args.quick else (DENSE, GRIDS)
    spec = [(k, n, g) for k, ns in (("dense", dense), ("grid", grids)) for n in ns for g in GAMMAS
            if not args.only or args.only in f"{k}-{n}"]
    rounds = args.rounds or (1 if args.quick else 3)
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    rows = bench(spec, rounds, args.timeout, out, log)
    table = summarize(rows)
    (out / "lp.md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
