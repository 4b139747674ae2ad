"""Reward-bounded reachability and long-run averages against Storm:
``python -m benchmarks.bench_reward_bounded [--quick] [--rounds K] [--out DIR]
[--only reward-bounds|long-run]``.

Two tables, each tool a whole process on the same input, interleaved round by round:

- **reward bounds** -- the QComp instances with reward-bounded results of at most 10^6
  states (firewire.false's ``deadline``: ``Pmin=? [ F^{rew{"time"}<=deadline} ... ]``;
  eajs's ``ProbUtil``: ``Pmax=? [ F^{rew{"utilityLocal"}>=B} emptyBattery ]``): ours
  builds the PRISM model and calls :func:`checker.reward_bounded.reward_bounded_reachability`
  with the property's target, reward and bound (written out here per family: the
  property language is parsed elsewhere), Storm parses the model and the property file,
  builds the model for the property and checks it (``only_initial_states``: Storm's
  reward unfolding answers for the initial state only);
- **long-run averages** -- models with many small end components (rings, and transient
  states choosing between them), written once as DRN by our writer: ours reads it and
  calls :func:`checker.longrun.long_run_average` for the maximum and the minimum, Storm
  reads it and checks ``R{"r"}max=? [ LRA ]`` and ``R{"r"}min=? [ LRA ]``.

Values are compared with the exact references (reward bounds: ``index.json``; long-run:
each other, Storm's default engine being precise to 1e-6). Writes ``reward_bounded.json``
and ``.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from fractions import Fraction
from pathlib import Path

from benchmarks.harness import interleave, paired_ratio, run_process, write_markdown
from benchmarks.instances import SHARED

PY = sys.executable
QCOMP = SHARED / "qcomp"

#: (name, family, model file, props file, constants, property, states in index.json)
INSTANCES = [
    (f"firewire.false d={d} t={t}", "firewire", "firewire.false.prism", "firewire.false.props",
     f"delay={d},deadline={t}", "deadline", n)
    for d, n in ((3, 4093), (36, 212268)) for t in (200, 400, 600, 800)
] + [
    (f"eajs.{k}", "eajs", f"eajs.{k}.prism", "eajs.props", f"energy_capacity={e},B={b}", "ProbUtil", n)
    for k, e, b, n in ((2, 100, 5, 12828), (3, 150, 7, 143155), (4, 200, 9, 872410))
]
QUICK = {"firewire.false d=3 t=200", "firewire.false d=3 t=800", "eajs.2"}
#: (name, rings, ring size) of the long-run instances
LRA_INSTANCES = [("10,000 rings of 3", 10_000, 3), ("100,000 rings of 4", 100_000, 4)]


def _reference(family: str, consts: str, prop: str) -> Fraction | None:
    sys.set_int_max_str_digits(0)
    idx = json.loads((QCOMP / family / "index.json").read_text())
    want = dict(kv.split("=") for kv in consts.split(","))
    for f in idx["files"]:
        for ov in f.get("open-parameter-values", []):
            vals = {v["name"]: str(v["value"]) for v in ov["values"]}
            if all(vals.get(k) == v for k, v in want.items() if k in vals) and \
                    all(k in want for k in vals):
                for r in ov.get("results", []):
                    if r["property"] == prop:
                        v = r["value"]
                        return Fraction(int(v["num"]), int(v["den"])) if isinstance(v, dict) \
                            else Fraction(str(v))
    return None


# ------------------------------------------------------------------ the runners
def ours_reward_bounded(model: str, family: str, consts: str) -> dict:
    """Build and solve one instance (our process)."""
    import numpy as np

    t0 = time.perf_counter()
    from ltlmdp.io import load_model

    from checker.reward_bounded import reward_bounded_reachability

    c = {k: int(v) for k, v in (kv.split("=") for kv in consts.split(","))}
    if family == "firewire":
        m = load_model(model, constants=c)
        s1, s2 = m.valuations.column("s1"), m.valuations.column("s2")
        target = ((s1 == 8) & (s2 == 7)) | ((s1 == 7) & (s2 == 8))
        reward, bound, rel, minimize = m.action_rewards["time"], c["deadline"], "<=", True
    else:
        m = load_model(model, constants={"energy_capacity": c["energy_capacity"]})
        target = m.labels["emptyBattery"]
        reward = m.action_rewards["utilityLocal"] + m.state_rewards.get(
            "utilityLocal", np.zeros(m.n_states))[m.choice_state]
        bound, rel, minimize = c["B"], ">=", False
    t1 = time.perf_counter()
    v, lo, hi = reward_bounded_reachability(m, np.ones(m.n_states, dtype=bool), target, reward,
                                            bound, rel, minimize=minimize)
    t2 = time.perf_counter()
    s0 = m.initial
    return {"value": float(v[s0]), "bounds": [float(lo[s0]), float(hi[s0])],
            "states": m.n_states, "build": t1 - t0, "check": t2 - t1}


def storm_reward_bounded(model: str, props: str, consts: str, prop: str) -> dict:
    """Storm: parse, build for the property, check at the initial state (its process)."""
    import stormpy

    t0 = time.perf_counter()
    prog = stormpy.parse_prism_program(model)
    ps = stormpy.parse_properties(Path(props).read_text(), prog, property_filter={prop})
    prog, ps = stormpy.instantiate_constants(prog, consts, ps)
    sm = stormpy.build_model(prog, ps)
    t1 = time.perf_counter()
    res = stormpy.model_checking(sm, ps[0], only_initial_states=True)
    t2 = time.perf_counter()
    return {"value": float(res.get_value(sm.initial_states[0])), "states": sm.nr_states,
            "build": t1 - t0, "check": t2 - t1}


def ours_lra(drn: str) -> dict:
    t0 = time.perf_counter()
    from ltlmdp.io import load_model

    from checker.longrun import long_run_average

    m = load_model(drn)
    t1 = time.perf_counter()
    out = {}
    for opt, mn in (("max", False), ("min", True)):
        v, lo, hi = long_run_average(m, m.state_rewards["r"], m.action_rewards["r"], minimize=mn)
        out[opt] = [float(v[m.initial]), float(lo[m.initial]), float(hi[m.initial])]
    return {"values": out, "states": m.n_states, "build": t1 - t0, "check": time.perf_counter() - t1}


def storm_lra(drn: str) -> dict:
    import stormpy

    t0 = time.perf_counter()
    sm = stormpy.build_model_from_drn(drn)
    t1 = time.perf_counter()
    out = {}
    for opt in ("max", "min"):
        res = stormpy.model_checking(sm, stormpy.parse_properties(f'R{{"r"}}{opt}=? [ LRA ]')[0])
        out[opt] = float(res.get_value(sm.initial_states[0]))
    return {"values": out, "states": sm.nr_states, "build": t1 - t0, "check": time.perf_counter() - t1}


def many_mecs(n_mec: int, size: int, seed: int = 0):
    """Rings of *size* states (choice 0: the next state; choice 1: the next or the one after,
    1/2 each) and one transient state per ring, choosing between two random rings or moving
    on to a random later transient state; integer state and action rewards."""
    import numpy as np

    from ltlmdp.mdp import MDP

    rng = np.random.default_rng(seed)
    S = n_mec * size
    s = np.arange(S)
    base = s // size * size
    nxt = base + (s % size + 1) % size
    aft = base + (s % size + 2) % size
    j = np.arange(n_mec)
    later = np.minimum(j + 1 + rng.integers(0, 8, n_mec), n_mec - 1)
    ring_a = rng.integers(0, n_mec, n_mec) * size
    ring_b = rng.integers(0, n_mec, n_mec) * size
    last = later == j
    later_state = np.where(last, ring_b + 1, S + later)
    lens = np.concatenate([np.stack([np.ones(S, int), np.full(S, 2)], 1).ravel(),
                           np.stack([np.full(n_mec, 2), np.ones(n_mec, int)], 1).ravel()])
    succ = np.concatenate([np.stack([nxt, nxt, aft], 1).ravel(),
                           np.stack([ring_a, later_state, ring_b], 1).ravel()])
    prob = np.concatenate([np.tile([1.0, 0.5, 0.5], S), np.tile([0.5, 0.5, 1.0], n_mec)])
    n = S + n_mec
    m = MDP.from_arrays(np.arange(0, 2 * n + 1, 2), np.concatenate([[0], np.cumsum(lens)]), succ,
                        prob, state_rewards={"r": rng.integers(0, 5, n).astype(float)},
                        action_rewards={"r": rng.integers(0, 3, 2 * n).astype(float)})
    return m


def _runner(args: list[str]) -> list[str]:
    return [PY, "-m", "benchmarks.bench_reward_bounded", "--run", *args]


def _parse(run) -> dict | None:
    if run.returncode != 0:
        return None
    try:
        return json.loads(run.stdout.strip().splitlines()[-1])
    except (json.JSONDecodeError, IndexError):
        return None


def _median(runs) -> float:
    ok = [r.wall for r in runs if r.returncode == 0]
    return statistics.median(ok) if ok else float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default=None)
    ap.add_argument("--only", choices=("reward-bounds", "long-run"), default=None,
                    help="run one of the two tables only")
    ap.add_argument("--run", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.run:   # one measured process
        what, *rest = args.run
        fn = {"ours-rb": ours_reward_bounded, "storm-rb": storm_reward_bounded,
              "ours-lra": ours_lra, "storm-lra": storm_lra}[what]
        print(json.dumps(fn(*rest)))
        return 0
    rows = []
    for name, fam, model, props, consts, prop, states in INSTANCES:
        if args.only == "long-run" or (args.quick and name not in QUICK):
            continue
        mf, pf = str(QCOMP / fam / model), str(QCOMP / fam / props)
        ref = _reference(fam, consts, prop)
        runs = interleave([("ours", lambda: run_process(_runner(["ours-rb", mf, fam, consts]))),
                           ("storm", lambda: run_process(_runner(["storm-rb", mf, pf, consts, prop])))],
                          args.rounds, progress=lambda t: print(f"{name}: {t}", file=sys.stderr))
        o, s = _parse(runs["ours"][-1]), _parse(runs["storm"][-1])
        rows.append({"instance": name, "states": states, "reference": float(ref) if ref is not None else None,
                     "ours": o and o["value"], "ours bounds": o and o["bounds"], "Storm": s and s["value"],
                     "ours (s)": _median(runs["ours"]), "Storm (s)": _median(runs["storm"]),
                     "ours / Storm": paired_ratio(runs["ours"], runs["storm"]),
                     "MB ours / Storm": f"{statistics.median(r.max_rss_mb for r in runs['ours']):.0f} / "
                                        f"{statistics.median(r.max_rss_mb for r in runs['storm']):.0f}"})
    lra_rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, n_mec, size in LRA_INSTANCES:
            if args.only == "reward-bounds" or (args.quick and n_mec > 10_000):
                continue
            from ltlmdp.io.drn import write_drn

            path = str(Path(tmp) / f"rings{n_mec}.drn")
            write_drn(many_mecs(n_mec, size), path)
            runs = interleave([("ours", lambda: run_process(_runner(["ours-lra", path]))),
                               ("storm", lambda: run_process(_runner(["storm-lra", path])))],
                              args.rounds, progress=lambda t: print(f"{name}: {t}", file=sys.stderr))
            o, s = _parse(runs["ours"][-1]), _parse(runs["storm"][-1])
            lra_rows.append({"instance": name, "states": n_mec * (size + 1),
                             "ours max / min": o and [o["values"]["max"][0], o["values"]["min"][0]],
                             "Storm max / min": s and [s["values"]["max"], s["values"]["min"]],
                             "ours (s)": _median(runs["ours"]), "Storm (s)": _median(runs["storm"]),
                             "ours / Storm": paired_ratio(runs["ours"], runs["storm"])})
    text = ("Reward-bounded reachability (whole process: build + solve)\n\n"
            + write_markdown(rows, list(rows[0]) if rows else ["instance"])
            + "\n\nLong-run average, maximum and minimum (whole process: read DRN + both)\n\n"
            + write_markdown(lra_rows, list(lra_rows[0]) if lra_rows else ["instance"]))
    print(text)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "reward_bounded.json").write_text(json.dumps({"reward_bounded": rows, "long_run": lra_rows},
                                                            indent=1))
        (out / "reward_bounded.md").write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
