"""The benchmark harness: ``python -m benchmarks run [--quick] [--json] [--out DIR]``,
``python -m benchmarks summary DIR`` for one row per instance of a finished run,
``python -m benchmarks fidelity [--json]``, the paper's claims beside our measurements
(:mod:`benchmarks.fidelity`, writes ``docs/fidelity.md``);
``python -m benchmarks build [--quick] [--out DIR]`` times the PRISM-language builder
against Storm's (:mod:`benchmarks.bench_build`), ``build-summary DIR`` prints its table again;
``python -m benchmarks props`` checks QComp properties against Storm and their exact
references (:mod:`benchmarks.bench_props`), ``props-summary DIR`` prints that table again;
``python -m benchmarks prism-tests`` runs PRISM's own tests (:mod:`benchmarks.prism_suite`).
``python -m benchmarks docs DIR ...`` writes ``docs/benchmarks.md``'s sections from the
results folders of those runs, each with its commit and machine (:mod:`benchmarks.docs`).
``python -m benchmarks lp`` times the discounted LP against policy iteration
(:mod:`benchmarks.bench_lp`).
``python -m benchmarks learners`` runs every learner side by side as one campaign
(:mod:`benchmarks.learners`), ``python -m benchmarks campaign`` the campaign engine against
the same jobs in sequence (:mod:`benchmarks.bench_campaign`).

Every tool is measured as a whole process on the same input file, tools are
interleaved round by round, and ratios are taken per round (see
:mod:`benchmarks.harness`). Writes ``results.csv``, ``results.md``,
``results.json`` and ``scaling.png`` (when matplotlib is installed) to the
output folder, and prints the Markdown table (or the JSON with ``--json``).

Instances (see :mod:`benchmarks.instances`): the paper's gridworld dynamics
scaled from 10x10 up, random labelled MDPs with fractional Pmax, the paper's
5x5 gridworld case study, the traffic case study, and the public reference
set in ``tests/data``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

from benchmarks import instances as inst
from benchmarks import summary
from benchmarks.harness import (Run, interleave, paired_ratio, plot, run_process, write_csv,
                                write_markdown)

PY = sys.executable


#: product-size limits (estimated product states) of the synthesis runs: PI and VI up to
#: the 650x650 grid (1.1M product states), the LP up to 1.1e5 product states
SYNTH_LIMITS = (("pi", 1_200_000), ("vi", 400_000), ("lp", 110_000))
#: name suffix of the tools run on our writer's file of an instance (besides the default file)
OURS_SUFFIX = " [ltlmdp drn]"


def _tools(instance: inst.Instance, quick: bool, exact_timeout: float = 120.0
           ) -> list[tuple[str, list[str], float]]:
    """(name, command, timeout) of every tool that fits the instance.

    ``ltlmdp check`` and Storm also run on our writer's file (``instance.ours``),
    under names ending in :data:`OURS_SUFFIX`.
    """
    f, ltl = str(instance.path), instance.ltl
    const = ["--const", instance.const] if instance.const else []
    tools: list[tuple[str, list[str], float]] = [
        ("ltlmdp check", [PY, "-m", "ltlmdp", "check", f, *const, "--ltl", ltl, "--json"], 600),
    ]
    if inst.have_stormpy() and instance.storm_property:
        tools.append(("storm", [PY, "-m", "benchmarks.storm_runner", f, instance.storm_property,
                                *const], 600))
        if 0 < instance.states <= (5_000 if quick else 30_000):
            tools.append(("storm exact",
                          [PY, "-m", "benchmarks.storm_runner", f, instance.storm_property,
                           "--exact", *const], exact_timeout))
    if instance.ours is not None:
        g = str(instance.ours)
        tools.append(("ltlmdp check" + OURS_SUFFIX,
                      [PY, "-m", "ltlmdp", "check", g, "--ltl", ltl, "--json"], 600))
        if inst.have_stormpy() and instance.storm_property:
            tools.append(("storm" + OURS_SUFFIX,
                          [PY, "-m", "benchmarks.storm_runner", g, instance.storm_property], 600))
    if instance.synth:
        for method, limit in SYNTH_LIMITS:
            if quick and method == "vi":
                continue
            if instance.product_hint <= limit:
                tools.append((f"ltlmdp synth {method}",
                              [PY, "-m", "ltlmdp", "synth", f, "--ltl", ltl, "--method", method,
                               "--no-search", "--json"], 900))
        # pymdptoolbox cycles to its iteration limit on products with tied actions
        # (minutes at a few thousand states), so it runs on the random models and the
        # paper's 5x5 grid only
        if (inst.have_mdptoolbox() and instance.kind in ("random", "case")
                and instance.product_hint <= (1_000 if quick else 5_000)):
            # on our writer's file: pymdptoolbox wants rows that sum to 1 within its own
            # tolerance, which 10-digit probabilities miss
            tools.append(("pymdptoolbox pi",
                          [PY, "-m", "benchmarks.mdptoolbox_runner", str(instance.ours or f), ltl,
                           "--max-iter", "100" if quick else "1000"], 1800))
    return tools


def _base(tool: str) -> str:
    """The tool's name without :data:`OURS_SUFFIX`."""
    return tool[: -len(OURS_SUFFIX)] if tool.endswith(OURS_SUFFIX) else tool


def _answer(tool: str, run: Run) -> tuple[float | None, dict]:
    tool = _base(tool)
    if run.returncode != 0:
        return None, {}
    try:
        out = run.json()
    except json.JSONDecodeError:
        return None, {}
    if tool.startswith("storm"):
        return out.get("value"), {"read": out.get("read"), "check": out.get("check")}
    if tool == "ltlmdp check":
        return out.get("pmax"), dict(out.get("timings", {}))
    if tool.startswith("ltlmdp synth"):
        return out.get("certified_probability"), dict(out.get("timings", {}))
    if tool.startswith("pymdptoolbox"):
        return out.get("value_initial"), {"solve": out.get("solve"),
                                          "iterations": out.get("iterations"),
                                          "converged": float(bool(out.get("converged")))}
    return None, {}


def run(args: argparse.Namespace) -> int:
    from ltlmdp.errors import OutputError
    from ltlmdp.util import check_output_dir

    out_dir = Path(args.out)
    try:  # a folder that cannot be written fails at once, not after the runs
        check_output_dir(out_dir, "--out folder")
        for name in ("results.csv", "results.md", "results.json", "scaling.png", "instances"):
            if (out_dir / name).is_dir() and name != "instances":
                raise OutputError(f"{out_dir / name} is a directory (expected a file)")
        out_dir.mkdir(parents=True, exist_ok=True)
    except OutputError as exc:
        print(f"python -m benchmarks: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"python -m benchmarks: {out_dir}: cannot create the --out folder: "
              f"{exc.strerror or exc}", file=sys.stderr)
        return 2
    from benchmarks.docs import save_run_info

    save_run_info(out_dir)
    log = (lambda msg: print(msg, file=sys.stderr, flush=True)) if not args.json else (lambda msg: None)
    if sys.stderr.isatty() and args.json:
        log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    t_start = time.perf_counter()
    # a peer that is not installed leaves its columns empty: say so, once, at the start
    for peer, present, how in (("Storm", inst.have_stormpy(), "pip install stormpy==2.0.0"),
                               ("pymdptoolbox", inst.have_mdptoolbox(), "pip install pymdptoolbox")):
        if not present:
            print(f"python -m benchmarks: {peer} is not installed ({how}); its columns stay empty",
                  file=sys.stderr, flush=True)
    instances = inst.build_instances(out_dir / "instances", quick=args.quick, only=args.only, log=log)
    rows = []
    rounds = args.rounds or (1 if args.quick else 2)
    for k, instance in enumerate(instances):
        tools = _tools(instance, args.quick, args.exact_timeout)
        if args.tools:
            wanted = {t.strip() for t in args.tools.split(",")}
            tools = [t for t in tools if t[0] in wanted or _base(t[0]) in wanted]
        jobs = [(name, (lambda cmd=cmd, to=to: run_process(cmd, timeout=to))) for name, cmd, to in tools]
        log(f"[{k + 1}/{len(instances)}] {instance.name}: {len(tools)} tools x {rounds} rounds")
        runs = interleave(jobs, rounds)
        ref_exact = instance.exact
        if ref_exact is None and "storm exact" in runs:
            r = runs["storm exact"][0]
            if r.returncode == 0:
                ref_exact = r.json().get("value")
        mdp_states = instance.states  # unknown (0) for a PRISM file: Storm's count
        for r in runs.get("storm", []) if not mdp_states else []:
            if r.returncode == 0:
                mdp_states = r.json().get("states", 0)
        size = instance.product_hint  # the real product size, when ltlmdp check reports it
        for r in runs.get("ltlmdp check", []):
            if r.returncode == 0:
                size = r.json().get("product", {}).get("states", size)
        timeouts = {name: to for name, _, to in tools}
        for name, _, _ in tools:
            rs = runs[name]
            answer, phases = _answer(name, rs[-1])
            ok = [r for r in rs if r.returncode == 0]
            ours_file = name.endswith(OURS_SUFFIX)
            fmt = inst.FORMAT_OURS if ours_file else instance.fmt
            peer = runs.get("storm" + OURS_SUFFIX if ours_file else "storm")
            row = {
                "instance": instance.name,
                "kind": instance.kind,
                "tool": _base(name),
                "format": fmt,
                "default_file": not ours_file,
                "file": str(instance.ours if ours_file else instance.path),
                "file_mb": (instance.ours if ours_file else instance.path).stat().st_size / 2**20,
                "mdp_states": mdp_states,
                "product_states": size,
                "wall_median": statistics.median(r.wall for r in ok) if ok else math.nan,
                "cpu_median": statistics.median(r.user + r.sys for r in ok) if ok else math.nan,
                "max_rss_mb": max((r.max_rss_mb for r in ok), default=math.nan),
                "runs": len(rs),
                "failed": len(rs) - len(ok),
                "answer": answer,
            }
            if peer and not _base(name).startswith("storm"):
                row["ratio_vs_storm"] = paired_ratio(rs, peer)
                storm_ok = [r for r in peer if r.returncode == 0]
                if ok and storm_ok:
                    row["memory_ratio_vs_storm"] = (max(r.max_rss_mb for r in ok)
                                                    / max(r.max_rss_mb for r in storm_ok))
            if name == "ltlmdp synth lp" and "ltlmdp synth pi" in runs:
                row["ratio_vs_pi"] = paired_ratio(rs, runs["ltlmdp synth pi"])
            if _base(name).startswith("ltlmdp check") or _base(name).startswith("storm"):
                ref, tol = ref_exact, (1e-9 if _base(name) != "storm" else 1e-6)
                if ref is None and peer and _base(name) != "storm":  # no exact answer: Storm's float one
                    ref, tol = _answer("storm", peer[-1])[0], 1e-6
                row["agrees"] = (None if ref is None or answer is None else abs(answer - ref) <= tol)
            for ph, v in phases.items():
                if isinstance(v, (int, float)):
                    row[f"t_{ph}"] = v
            if not ok and rs[-1].returncode == -9:
                row["error"] = f"killed after the {timeouts[name]:g} s time limit"
            elif not ok:
                row["error"] = (rs[-1].stderr.strip().splitlines() or ["?"])[-1][:200]
            rows.append(row)
        _write_outputs(rows, out_dir)  # after every instance, so that a cut-short run keeps its rows
        # the discounted solve against pymdptoolbox, phase against phase
        if "pymdptoolbox pi" in runs and "ltlmdp synth pi" in runs:
            ours = _answer("ltlmdp synth pi", runs["ltlmdp synth pi"][-1])[1]
            a = ours.get("solve", ours.get("synthesize"))  # ours includes certification and Pmax
            b = _answer("pymdptoolbox pi", runs["pymdptoolbox pi"][-1])[1].get("solve")
            if a and b:
                for row in rows:
                    if row["instance"] == instance.name and row["tool"] == "pymdptoolbox pi":
                        row["solve_ratio_pymdptoolbox_over_pi"] = b / a
    table, plotted = _write_outputs(rows, out_dir)
    log(f"done in {time.perf_counter() - t_start:.1f} s; wrote {out_dir}/results.{{csv,md,json}}"
        + (" and scaling.png" if plotted else ""))
    if args.json:
        print(json.dumps(rows, indent=1, default=str))
    else:
        print(table)
    return 0


COLUMNS = ["instance", "tool", "format", "mdp_states", "product_states", "wall_median",
           "ratio_vs_storm", "max_rss_mb", "answer", "agrees"]


def _write_outputs(rows: list[dict], out_dir: Path) -> tuple[str, bool]:
    write_csv(rows, out_dir / "results.csv")
    table = write_markdown(rows, COLUMNS, out_dir / "results.md")
    (out_dir / "results.json").write_text(json.dumps(rows, indent=1, default=str))
    plotted = plot([r for r in rows if r["kind"] == "scaling"], out_dir / "scaling.png")
    return table, plotted


def fidelity(args: argparse.Namespace) -> int:
    """``python -m benchmarks fidelity``: see :mod:`benchmarks.fidelity`."""
    from benchmarks import fidelity as fid

    out = Path(args.out)
    if not out.parent.is_dir():
        print(f"python -m benchmarks fidelity: {out.parent} is not a folder (for --out {out})",
              file=sys.stderr)
        return 2
    log = (lambda msg: print(msg, file=sys.stderr, flush=True))
    report = fid.run(quick=args.quick, seeds=args.seeds, log=log)
    command = "python -m benchmarks fidelity" + (" --quick" if args.quick else "") + (
        f" --seeds {args.seeds}" if args.seeds is not None else "")
    text = fid.write_markdown(report, None, command=command)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)
    log(f"wrote {out} ({len(report['claims'])} claims, {report['seconds']} s)")
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        for c in report["claims"]:
            print(f"{c['verdict']:>14}  {c['id']}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description="ltlmdp benchmark harness")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run the benchmark set")
    r.add_argument("--quick", action="store_true", help="small instances only, one round (about a minute)")
    r.add_argument("--json", action="store_true", help="print the rows as JSON instead of a table")
    r.add_argument("--out", default="bench-out", help="output folder (default: bench-out)")
    r.add_argument("--rounds", type=int, default=0, help="interleaved rounds per instance (default 2; 1 with --quick)")
    r.add_argument("--only", default=None, help="run only instances whose name contains this text")
    r.add_argument("--exact-timeout", type=float, default=120.0,
                   help="time limit in seconds of each Storm exact run (default 120)")
    r.add_argument("--tools", default=None,
                   help="comma-separated tool names to run (e.g. 'ltlmdp check,storm')")
    r.set_defaults(func=run)
    s = sub.add_parser("summary", help="one row per instance from a run's results.json")
    s.add_argument("dir", help="the --out folder of a run")
    s.set_defaults(func=lambda a: summary.main([a.dir]))
    f = sub.add_parser("fidelity", help="the paper's claims beside our measurements (writes docs/fidelity.md)",
                       description="Recompute every checkable claim of the paper, set it beside our "
                                   "measurement with a verdict, and write the Markdown report.")
    f.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    f.add_argument("--out", default="docs/fidelity.md", help="Markdown output (default docs/fidelity.md)")
    f.add_argument("--quick", action="store_true",
                   help="reduced settings (1 seed, short learning, no parameter scan): for tests")
    f.add_argument("--seeds", type=int, default=None, help="grid-world seeds (default 10; 1 with --quick)")
    f.set_defaults(func=fidelity)
    from benchmarks import bench_build

    b = sub.add_parser("build", help="build speed of PRISM-language models against Storm's")
    b.add_argument("--quick", action="store_true", help="the small instances only, one round")
    b.add_argument("--out", default="bench-out", help="output folder (default: bench-out)")
    b.add_argument("--rounds", type=int, default=0, help="interleaved rounds (default 2; 1 with --quick)")
    b.add_argument("--only", default=None, help="only instances whose name contains this text")
    b.add_argument("--set", default="all", choices=("all", "mdp", "deep", "dtmc", "jani"),
                   help="one set of rows: QComp MDPs and examples, deep generated models, QComp "
                        "DTMCs, or QComp models in JANI (default: all)")
    b.add_argument("--timeout", type=float, default=900.0, help="time limit of each run in seconds")
    b.set_defaults(func=bench_build.run)
    bs = sub.add_parser("build-summary", help="the table of a build run from its build.json")
    bs.add_argument("dir", help="the --out folder of `python -m benchmarks build`")
    bs.set_defaults(func=lambda a: bench_build.summary_main(a.dir))
    from benchmarks import bench_props, prism_suite

    pr = sub.add_parser("props", help="QComp properties (--props) against Storm, with exact references")
    pr.add_argument("--quick", action="store_true", help="the instances of at most 20,000 states, one round")
    pr.add_argument("--out", default="bench-out", help="output folder (default: bench-out)")
    pr.add_argument("--rounds", type=int, default=0, help="interleaved rounds (default 2; 1 with --quick)")
    pr.add_argument("--only", default=None, help="only instances whose name contains this text")
    pr.add_argument("--kind", choices=("all", "reach", "rewards"), default="all",
                    help="the probabilistic-reachability instances, the expected rewards and "
                         "steps, or both (default)")
    pr.add_argument("--min-states", type=int, default=0,
                    help="only instances of at least this many states (index.json's count)")
    pr.add_argument("--timeout", type=float, default=900.0, help="time limit of each run in seconds")
    pr.add_argument("--no-storm", action="store_true", help="ltlmdp alone (values against the references)")
    pr.add_argument("--set", default="all", choices=("all", "prism", "jani"),
                    help="the PRISM files of the QComp families, their JANI files, or both "
                         "(default: all)")
    pr.set_defaults(func=bench_props.run)
    ps = sub.add_parser("props-summary", help="the table of a props run from its props.json")
    ps.add_argument("dir", help="the --out folder of `python -m benchmarks props`")
    ps.set_defaults(func=lambda a: bench_props.summary_main(a.dir))
    pt = sub.add_parser("prism-tests", help="PRISM's own verification tests (RESULT lines), a row per folder")
    pt.add_argument("--verbose", action="store_true", help="one line per property")
    pt.add_argument("--out", default=None, help="also write the table and the run's commit and "
                                                "machine to this folder (for `docs`)")
    pt.set_defaults(func=lambda a: prism_suite.main((["--verbose"] if a.verbose else [])
                                                    + (["--out", a.out] if a.out else [])))
    dc = sub.add_parser("docs", add_help=False,
                        help="write docs/benchmarks.md's sections from the results folders of "
                             "runs (see benchmarks/docs.py)")
    dc.set_defaults(func=None, module="benchmarks.docs")
    lr = sub.add_parser("learners", add_help=False,
                        help="every learner on the grid world, traffic and the shared small models, "
                             "as one campaign: table and learning curves (see benchmarks/learners.py)")
    lr.set_defaults(func=None, module="benchmarks.learners")
    lpb = sub.add_parser("lp", add_help=False,
                         help="the discounted LP against policy iteration on dense random MDPs "
                              "and the grid world's products (see benchmarks/bench_lp.py)")
    lpb.set_defaults(func=None, module="benchmarks.bench_lp")
    cp = sub.add_parser("campaign", add_help=False,
                        help="200 small jobs on a 2-worker LocalCluster against the same jobs in "
                             "sequence (see benchmarks/bench_campaign.py)")
    cp.set_defaults(func=None, module="benchmarks.bench_campaign")
    args, rest = ap.parse_known_args(argv)
    if args.func is None:  # the subcommand parses its own options
        import importlib

        return importlib.import_module(args.module).main(rest)
    args = ap.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
