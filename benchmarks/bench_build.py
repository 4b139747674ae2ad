"""Build speed of PRISM-language models: ``python -m benchmarks build [--quick] [--out DIR]``.

Each instance is a PRISM file of ``tests/data`` with constant values.
Two tools build it, each as a whole process, interleaved round by round:
``ltlmdp info FILE --const ... --json`` (parse, check, build, print the sizes) and
``stormpy.build_model`` on the same file (:mod:`benchmarks.storm_build_runner`).
Per instance: the sizes both report (they must be equal), the median wall time of
each, the median of the per-round ratios, states per second, peak resident memory.
Below the table: the exponent ``b`` of ``time ~ states^b`` fitted (least squares in
log-log) over the instances of at least 10^4 states, per tool.

Writes ``build.json``, ``build.csv`` and ``build.md`` to ``--out`` and prints the
table; ``python -m benchmarks build-summary DIR`` prints it again from ``build.json``.

Three sets of rows (``--set``): ``mdp``, QComp MDPs and PRISM examples up to about
1.5 million states; ``deep``, generated models whose breadth-first layers are narrow and
many (the exploration's cost per layer shows there) -- a chain ``x : [0..N]`` with
``x<N -> 0.5:(x'=x+1) + 0.5:(x'=x)`` at N = 10^5 and 10^6 (a DTMC and an MDP), a
two-dimensional random walk of 707 x 707 = 499,849 states, and a 250,000-step timer
beside a three-state module (750,003 states); ``dtmc``, every QComp DTMC of
``tests/data/qcomp-dtmc`` of at most 10^6 states (index.json's count; herman.19 left out,
see :data:`DTMC_LEFT_OUT`); ``jani``, every JANI instance of ``tests/data/qcomp-jani``
(Storm through ``stormpy.parse_jani_model``; consensus and zeroconf are also PRISM rows
of ``mdp``, to compare the two front ends). Storm builds each without properties, as
``ltlmdp info`` does (index.json may count a build cut by a property).

``phil-nofair6`` is written here: the PRISM example ``phil-nofair5.nm`` of the
shared set generalised to six philosophers (the shared set leaves it out for its
size), as the example's own generator would (the same module, renamed around the ring);
the deep rows' files likewise (:data:`GENERATED`).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from benchmarks.harness import interleave, paired_ratio, run_process, write_csv, write_markdown
from benchmarks.instances import SHARED, have_stormpy

PY = sys.executable


@dataclass(frozen=True)
class BuildInstance:
    name: str
    path: str          # below tests/data, or "generated:NAME"
    constants: str     # "N=6,K=2" or ""
    group: str = "mdp"


def _chain(kind: str, n: int) -> str:
    return (f"{kind}\nconst int N = {n};\nmodule chain\n  x : [0..N] init 0;\n"
            "  [] x<N -> 0.5:(x'=x+1) + 0.5:(x'=x);\nendmodule\nlabel \"done\" = x=N;\n")


def _walk(n: int) -> str:
    return (f"dtmc\nconst int N = {n};\nmodule walk\n  x : [0..N] init 0; y : [0..N] init 0;\n"
            "  [] true -> 0.25:(x'=min(x+1,N)) + 0.25:(x'=max(x-1,0))\n"
            "           + 0.25:(y'=min(y+1,N)) + 0.25:(y'=max(y-1,0));\nendmodule\n"
            "label \"corner\" = x=N & y=N;\n")


def _timer(t: int) -> str:
    return (f"dtmc\nconst int T = {t};\nmodule timer\n  t : [0..T] init 0;\n"
            "  [tick] t<T -> (t'=t+1);\n  [tick] t=T -> true;\nendmodule\n"
            "module worker\n  s : [0..2] init 0;\n  [tick] s=0 -> 0.9:(s'=0) + 0.1:(s'=1);\n"
            "  [tick] s=1 -> 0.5:(s'=2) + 0.5:(s'=0);\n  [tick] s=2 -> (s'=0);\nendmodule\n"
            "label \"busy\" = s=2;\n")


#: the generated models: file name -> text
GENERATED = {
    "chain-1e5.pm": _chain("dtmc", 10 ** 5), "chain-1e6.pm": _chain("dtmc", 10 ** 6),
    "chain-1e6.nm": _chain("mdp", 10 ** 6), "walk2d-707.pm": _walk(706), "timer-250k.pm": _timer(250_000),
}
#: QComp DTMCs of at most 10^6 states not benchmarked, and why
DTMC_LEFT_OUT = {"herman.19.prism": "3^19 = 1.16e9 transitions: about 14 GB for its matrix alone"}
DTMC_MAX_STATES = 1_000_000


def _jani_instances() -> list[BuildInstance]:
    """Every JANI instance of ``qcomp-jani`` (:func:`benchmarks.bench_props.jani_instances`:
    at most 10^6 states by index.json), once per file and constants."""
    from benchmarks.bench_props import jani_instances

    out, seen = [], set()
    for i in jani_instances():
        rel = str(i.model.relative_to(SHARED))
        if (rel, i.constants) in seen:
            continue
        seen.add((rel, i.constants))
        out.append(BuildInstance(f"{i.name} (jani)", rel, i.constants, "jani"))
    return out


def _dtmc_instances() -> list[BuildInstance]:
    """Every instance of ``qcomp-dtmc/*/index.json`` of at most DTMC_MAX_STATES states."""
    out = []
    root = SHARED / "qcomp-dtmc"
    for index in sorted(root.glob("*/index.json")):
        doc = json.loads(index.read_text(), parse_int=lambda t: int(t) if len(t) < 4000 else 0)
        for f in doc["files"]:
            src = next(x for x in f["original-file"] if x.endswith((".prism", ".nm", ".pm")))
            if src in DTMC_LEFT_OUT or not (index.parent / src).exists():
                continue
            for ov in f.get("open-parameter-values", []) or [{}]:
                counts = [st["number"] for st in ov.get("states", []) if "number" in st]
                if not counts or min(counts) > DTMC_MAX_STATES:
                    continue
                const = ",".join(f"{v['name']}={v['value']}" for v in ov.get("values", []))
                name = Path(src).stem + (f" {const}" if const else "")
                out.append(BuildInstance(name, f"qcomp-dtmc/{index.parent.name}/{src}", const, "dtmc"))
    return out


#: up to about 1.5 million states, from every family the issue names
INSTANCES = [
    BuildInstance("philosophers-mdp.3", "qcomp/philosophers-mdp/philosophers-mdp.3.prism", ""),
    BuildInstance("consensus.4 K=2", "qcomp/consensus/consensus.4.prism", "K=2"),
    BuildInstance("consensus.4 K=4", "qcomp/consensus/consensus.4.prism", "K=4"),
    BuildInstance("consensus.6 K=2", "qcomp/consensus/consensus.6.prism", "K=2"),
    BuildInstance("csma.3-2", "qcomp/csma/csma.3-2.prism", ""),
    BuildInstance("csma.4-2", "qcomp/csma/csma.4-2.prism", ""),
    BuildInstance("csma.3-4", "qcomp/csma/csma.3-4.prism", ""),
    BuildInstance("wlan.3", "qcomp/wlan/wlan.3.prism", "COL=0"),
    BuildInstance("wlan.4", "qcomp/wlan/wlan.4.prism", "COL=0"),
    BuildInstance("wlan.5", "qcomp/wlan/wlan.5.prism", "COL=0"),
    BuildInstance("zeroconf K=2", "qcomp/zeroconf/zeroconf.prism", "N=20,K=2,reset=false"),
    BuildInstance("zeroconf K=4", "qcomp/zeroconf/zeroconf.prism", "N=20,K=4,reset=false"),
    BuildInstance("zeroconf K=6", "qcomp/zeroconf/zeroconf.prism", "N=20,K=6,reset=false"),
    BuildInstance("firewire.false 36/200", "qcomp/firewire/firewire.false.prism", "delay=36,deadline=200"),
    BuildInstance("firewire.true 3/400", "qcomp/firewire/firewire.true.prism", "delay=3,deadline=400"),
    BuildInstance("firewire.true 3/600", "qcomp/firewire/firewire.true.prism", "delay=3,deadline=600"),
    BuildInstance("phil-nofair5", "models/phil-nofair5.nm", ""),
    BuildInstance("phil-nofair6", "generated:phil-nofair6", ""),
    BuildInstance("chain 10^5 (dtmc)", "generated:chain-1e5.pm", "", "deep"),
    BuildInstance("chain 10^6 (dtmc)", "generated:chain-1e6.pm", "", "deep"),
    BuildInstance("chain 10^6 (mdp)", "generated:chain-1e6.nm", "", "deep"),
    BuildInstance("walk 707x707", "generated:walk2d-707.pm", "", "deep"),
    BuildInstance("timer 250k + module", "generated:timer-250k.pm", "", "deep"),
    *_dtmc_instances(),
    *_jani_instances(),
]
QUICK = ("philosophers-mdp.3", "consensus.4 K=2", "csma.3-2", "wlan.3", "zeroconf K=2",
         "phil-nofair5", "chain 10^5 (dtmc)", "brp N=64,MAX=5", "crowds TotalRuns=4,CrowdSize=5",
         "egl N=5,L=2")


def phil_nofair(n: int, template: str) -> str:
    """The N-philosopher version of ``phil-nofair5.nm`` (its text for N = 5)."""
    head = template.split("module phil2")[0]
    head = head.replace("p5", f"p{n}")                  # the right neighbour of philosopher 1
    ring = [f"module phil{k} = phil1 [ p1=p{k}, p2=p{k % n + 1}, p{n}=p{k - 1} ] endmodule"
            for k in range(2, n + 1)]
    rewards = re.search(r'rewards "num_steps".*?endrewards', template, re.S)
    hungry = "|".join(f"((p{k}>0)&(p{k}<8))" for k in range(1, n + 1))
    eat = "|".join(f"((p{k}>=8)&(p{k}<=9))" for k in range(1, n + 1))
    return (head + "\n".join(ring) + "\n\n" + (rewards.group(0) if rewards else "") + "\n\n"
            + f'label "hungry" = {hungry};\nlabel "eat" = {eat};\n')


def resolve(inst: BuildInstance, folder: Path) -> Path:
    if inst.path.startswith("generated:"):
        name = inst.path.partition(":")[2]
        if name in GENERATED:
            path, text = folder / name, GENERATED[name]
        else:
            n = int(name.removeprefix("phil-nofair"))
            path = folder / f"{name}.nm"
            text = phil_nofair(n, (SHARED / "models" / "phil-nofair5.nm").read_text())
        if not path.exists() or path.read_text() != text:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        return path
    return SHARED / inst.path


def fit_exponent(points: list[tuple[float, float]]) -> float:
    """b of ``t = a * n^b`` by least squares on (log n, log t)."""
    pts = [(math.log(n), math.log(t)) for n, t in points if n > 0 and t > 0]
    if len(pts) < 2:
        return math.nan
    mx = statistics.fmean(x for x, _ in pts)
    my = statistics.fmean(y for _, y in pts)
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    return sum((x - mx) * (y - my) for x, y in pts) / sxx if sxx else math.nan


COLUMNS = ["instance", "states", "transitions", "ltlmdp (s)", "Storm (s)", "ltlmdp / Storm",
           "ltlmdp states/s", "Storm states/s", "MB ltlmdp / Storm", "same sizes"]


def _row_cells(rows: dict[str, dict]) -> dict:
    ours, storm = rows.get("ltlmdp"), rows.get("storm")
    ref = ours or storm
    out = {"instance": ref["instance"], "states": f"{ref['states']:,}" if ref.get("states") else "",
           "transitions": f"{ref['transitions']:,}" if ref.get("transitions") else ""}

    def t(r):
        return "" if r is None or math.isnan(r["wall_median"]) else f"{r['wall_median']:.2f}"

    out["ltlmdp (s)"], out["Storm (s)"] = t(ours), t(storm)
    ratio = ours.get("ratio_vs_storm", math.nan) if ours else math.nan
    out["ltlmdp / Storm"] = "" if math.isnan(ratio) else f"{ratio:.2f}"
    for label, r in (("ltlmdp states/s", ours), ("Storm states/s", storm)):
        out[label] = "" if r is None or not r.get("states") or math.isnan(r["wall_median"]) else \
            f"{r['states'] / r['wall_median']:,.0f}"
    mb = [f"{r['max_rss_mb']:.0f}" if r and not math.isnan(r["max_rss_mb"]) else "" for r in (ours, storm)]
    out["MB ltlmdp / Storm"] = " / ".join(mb)
    same = ours and storm and ours.get("sizes") and ours.get("sizes") == storm.get("sizes")
    out["same sizes"] = "yes" if same else ("NO" if ours and storm and ours.get("sizes") and storm.get("sizes")
                                            else "")
    return out


#: the headings of the sets of rows, in the order printed
GROUPS = {"mdp": "QComp MDPs and PRISM examples", "deep": "Deep models (generated)",
          "dtmc": "QComp DTMCs (up to 10^6 states)", "jani": "QComp models in JANI (up to 10^6 states)"}


def _notes(rows: list[dict], by: dict[str, dict[str, dict]]) -> list[str]:
    notes = []
    for tool, label in (("ltlmdp", "ltlmdp info"), ("storm", "Storm (stormpy.build_model)")):
        pts = [(r["states"], r["wall_median"]) for r in rows if r["tool"] == tool
               and r.get("states") and r["states"] >= 10_000 and not math.isnan(r["wall_median"])]
        b = fit_exponent(pts)
        if not math.isnan(b) and len(pts) >= 3:
            notes.append(f"- {label}: time ~ states^{b:.2f} (least squares over the {len(pts)} "
                         "instances of at least 10^4 states)")
    big = [(name, t["ltlmdp"].get("ratio_vs_storm", math.nan)) for name, t in by.items()
           if "ltlmdp" in t and (t["ltlmdp"].get("states") or 0) >= 100_000
           and not math.isnan(t["ltlmdp"].get("ratio_vs_storm", math.nan))]
    if big:
        slower = [n for n, r in big if r > 1]
        notes.append(f"- from 10^5 states up: ltlmdp / Storm between {min(r for _, r in big):.2f} and "
                     f"{max(r for _, r in big):.2f} ({len(big)} instances"
                     + (f"; slower on {', '.join(slower)}" if slower else "; faster on every one") + ")")
    both = [t for t in by.values() if "ltlmdp" in t and "storm" in t]
    timed = [t for t in both if not math.isnan(t["ltlmdp"].get("ratio_vs_storm", math.nan))]
    if timed:
        fast = sum(1 for t in timed if t["ltlmdp"]["ratio_vs_storm"] <= 1.0)
        small = sum(1 for t in timed if t["ltlmdp"]["max_rss_mb"] <= t["storm"]["max_rss_mb"])
        notes.append(f"- at or below Storm's time on {fast} of {len(timed)} instances, its peak "
                     f"memory on {small}")
    differ = [n for n, t in by.items() if "ltlmdp" in t and "storm" in t and t["ltlmdp"].get("sizes")
              and t["storm"].get("sizes") and t["ltlmdp"]["sizes"] != t["storm"]["sizes"]]
    if differ:
        notes.append(f"- sizes differ from Storm's on: {', '.join(differ)}")
    return notes


def summarize(rows: list[dict]) -> str:
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r.get("group", "mdp"), []).append(r)
    parts = []
    for g in sorted(groups, key=lambda k: list(GROUPS).index(k) if k in GROUPS else len(GROUPS)):
        grows = groups[g]
        by: dict[str, dict[str, dict]] = {}
        for r in grows:
            by.setdefault(r["instance"], {})[r["tool"]] = r
        table = write_markdown([_row_cells(t) for t in by.values()], COLUMNS)
        notes = _notes(grows, by)
        head = f"### {GROUPS.get(g, g)}\n\n" if len(groups) > 1 else ""
        parts.append(head + table + ("\n" + "\n".join(notes) + "\n" if notes else ""))
    return "\n".join(parts)


def _sizes(run) -> list[int] | None:
    if run.returncode != 0:
        return None
    try:
        doc = run.json()
    except json.JSONDecodeError:
        return None
    return [doc.get("states"), doc.get("choices"), doc.get("transitions")]


def run(args: argparse.Namespace) -> int:
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    from benchmarks.docs import save_run_info

    save_run_info(out_dir)
    chosen = [i for i in INSTANCES if (not args.quick or i.name in QUICK)
              and (not args.only or args.only in i.name)
              and (getattr(args, "set", "all") in ("all", i.group))]
    rounds = args.rounds or (1 if args.quick else 2)
    rows: list[dict] = []
    t_start = time.perf_counter()
    for k, inst in enumerate(chosen):
        path = resolve(inst, out_dir / "instances")
        const = ["--const", inst.constants] if inst.constants else []
        jobs = [("ltlmdp", lambda p=path, c=const: run_process(
            [PY, "-m", "ltlmdp", "info", str(p), *c, "--json"], timeout=args.timeout))]
        if have_stormpy():
            jobs.append(("storm", lambda p=path, c=inst.constants: run_process(
                [PY, "-m", "benchmarks.storm_build_runner", str(p), c], timeout=args.timeout)))
        print(f"[{k + 1}/{len(chosen)}] {inst.name}: {len(jobs)} tools x {rounds} rounds",
              file=sys.stderr, flush=True)
        runs = interleave(jobs, rounds)
        for tool, rs in runs.items():
            ok = [r for r in rs if r.returncode == 0]
            sizes = next((s for s in map(_sizes, rs) if s), None)
            row = {"instance": inst.name, "tool": tool, "group": inst.group, "file": str(path),
                   "constants": inst.constants,
                   "states": sizes[0] if sizes else None, "choices": sizes[1] if sizes else None,
                   "transitions": sizes[2] if sizes else None, "sizes": sizes,
                   "wall_median": statistics.median(r.wall for r in ok) if ok else math.nan,
                   "cpu_median": statistics.median(r.user + r.sys for r in ok) if ok else math.nan,
                   "max_rss_mb": max((r.max_rss_mb for r in ok), default=math.nan),
                   "runs": len(rs), "failed": len(rs) - len(ok), "walls": [r.wall for r in rs]}
            if tool == "ltlmdp" and "storm" in runs:
                row["ratio_vs_storm"] = paired_ratio(rs, runs["storm"])
            if not ok:
                row["error"] = (rs[-1].stderr.strip().splitlines() or [f"exit {rs[-1].returncode}"])[-1][:200]
            rows.append(row)
        (out_dir / "build.json").write_text(json.dumps(rows, indent=1, default=str))
    write_csv(rows, out_dir / "build.csv")
    table = summarize(rows)
    (out_dir / "build.md").write_text(table)
    print(f"done in {time.perf_counter() - t_start:.0f} s; wrote {out_dir}/build.{{json,csv,md}}",
          file=sys.stderr)
    print(table, end="")
    return 0


def summary_main(directory: str) -> int:
    path = Path(directory) / "build.json"
    try:
        rows = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        print(f"benchmarks build-summary: {path}: {exc}", file=sys.stderr)
        return 2
    for r in rows:
        for k in ("wall_median", "cpu_median", "max_rss_mb", "ratio_vs_storm"):
            if k in r and not isinstance(r[k], (int, float)):
                r[k] = float(r[k])
    print(summarize(rows), end="")
    return 0
