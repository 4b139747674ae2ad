"""Process timing, interleaved runs, and the CSV / Markdown / plot outputs.

Every measured command runs as its own process; wall time comes from
``time.perf_counter`` around it, CPU time and peak resident memory from the
kernel's accounting of that child (``os.wait4``). Tools are interleaved
(A B C A B C ...) so that drift of the machine's speed hits all alike, and
ratios are taken per round before the median.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Run", "run_process", "interleave", "paired_ratio", "write_csv", "write_markdown", "plot"]


@dataclass
class Run:
    """One finished process."""

    wall: float
    user: float
    sys: float
    max_rss_mb: float
    returncode: int
    stdout: str
    stderr: str

    def json(self) -> dict:
        """The JSON object the process printed last (tools print one)."""
        lines = [ln for ln in self.stdout.strip().splitlines() if ln.strip()]
        text = self.stdout.strip()
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            return json.loads(lines[-1]) if lines else {}


#: runs as ``python -S -c _LAUNCHER REPORT CMD...``: starts CMD, waits for it and writes
#: its wall time and rusage to REPORT. A child's peak-memory count starts from the
#: memory of the process it was forked from (Linux carries the pre-exec high-water
#: mark over), so forking the tools from this small process instead of the harness,
#: which may hold big instances, keeps ``max_rss_mb`` the tool's own.
_LAUNCHER = """
import json, os, sys, time
report, cmd = sys.argv[1], sys.argv[2:]
t0 = time.perf_counter()
pid = os.posix_spawnp(cmd[0], cmd, os.environ)
_, status, ru = os.wait4(pid, 0)
wall = time.perf_counter() - t0
with open(report, "w") as fh:
    json.dump({"wall": wall, "user": ru.ru_utime, "sys": ru.ru_stime, "maxrss_kb": ru.ru_maxrss,
               "returncode": os.waitstatus_to_exitcode(status)}, fh)
"""


def tool_environment() -> dict[str, str]:
    """The environment the tools run in: this one, with Python's bytecode caches on.

    An installed package runs from compiled bytecode (pip compiles it at install time,
    an editable install writes ``__pycache__`` on first import); a shell with
    ``PYTHONDONTWRITEBYTECODE`` set would make every timed run of a Python tool
    recompile its modules from source, which no installed tool does. Both peers get
    the same environment.
    """
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def run_process(cmd: Sequence[str], *, timeout: float | None = None, env: dict | None = None) -> Run:
    """Run *cmd* to completion and account for its time and memory (``os.wait4``).

    The command is started by a small launcher process (see ``_LAUNCHER``) so
    that its peak resident memory is its own; on *timeout* the whole process
    group is killed and the run gets return code -9. *env* defaults to
    :func:`tool_environment`.
    """
    if env is None:
        env = tool_environment()
    compile_bytecode()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err, \
            tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "rusage.json"
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-S", "-c", _LAUNCHER, str(report), *cmd],
                                stdout=out, stderr=err, env=env, start_new_session=True)

        def kill() -> None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

        timer = threading.Timer(timeout, kill) if timeout else None
        if timer:
            timer.start()
        try:
            proc.wait()
        finally:
            if timer:
                timer.cancel()
        wall = time.perf_counter() - t0
        out.seek(0)
        err.seek(0)
        stdout = out.read().decode(errors="replace")
        stderr = err.read().decode(errors="replace")
        try:
            r = json.loads(report.read_text())
        except (OSError, json.JSONDecodeError):  # killed, or the command could not start
            return Run(wall, float("nan"), float("nan"), float("nan"),
                       proc.returncode if proc.returncode else -9, stdout, stderr)
    return Run(r["wall"], r["user"], r["sys"], r["maxrss_kb"] / 1024.0, r["returncode"], stdout, stderr)


_COMPILED = False


def compile_bytecode() -> None:
    """Write the bytecode caches of this checkout's packages (once per process), as an
    installation does, so that no timed run compiles them (see :func:`tool_environment`)."""
    global _COMPILED
    if _COMPILED:
        return
    import compileall

    root = Path(__file__).resolve().parents[1]
    for pkg in ("ltlmdp", "checker", "synth", "benchmarks"):
        if (root / pkg).is_dir():
            compileall.compile_dir(str(root / pkg), quiet=1)
    _COMPILED = True


def interleave(
    jobs: Sequence[tuple[str, Callable[[], Run]]], rounds: int, *, progress: Callable[[str], None] | None = None
) -> dict[str, list[Run]]:
    """Run each job once per round, in turn; returns the runs per job name (the
    checkout's bytecode compiled first, :func:`compile_bytecode`)."""
    compile_bytecode()
    out: dict[str, list[Run]] = {name: [] for name, _ in jobs}
    for r in range(rounds):
        for name, job in jobs:
            if progress:
                progress(f"round {r + 1}/{rounds}: {name}")
            out[name].append(job())
    return out


def paired_ratio(a: list[Run], b: list[Run], a_ok: tuple[int, ...] = (0,)) -> float:
    """Median over rounds of wall(a)/wall(b) (rounds where both succeeded; *a_ok*: the
    exit codes that count as success for *a*, e.g. 1 for a property that is false)."""
    ratios = [x.wall / y.wall for x, y in zip(a, b)
              if x.returncode in a_ok and y.returncode == 0 and y.wall > 0]
    return statistics.median(ratios) if ratios else float("nan")


def write_csv(rows: list[dict], path: Path) -> None:
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow(r)


def _fmt(v) -> str:
    if isinstance(v, float):
        if v != v:
            return "–"
        if abs(v) >= 100:
            return f"{v:.0f}"
        if abs(v) >= 1:
            return f"{v:.2f}"
        return f"{v:.3g}"
    return "" if v is None else str(v)


def write_markdown(rows: list[dict], columns: Sequence[str], path: Path | None = None) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c)) for c in columns) + " |")
    text = "\n".join(lines) + "\n"
    if path is not None:
        path.write_text(text)
    return text


def plot(rows: list[dict], path: Path, *, x: str = "product_states", y: str = "wall_median") -> bool:
    """Log-log plot of time against size per tool; False when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, ax = plt.subplots(figsize=(6, 4))
    tools = sorted({r["tool"] for r in rows})
    drawn = 0
    for t in tools:
        pts = sorted((r[x], r[y]) for r in rows if r["tool"] == t and r.get(x) and r.get(y) == r.get(y))
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=t)
            drawn += 1
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(x.replace("_", " "))
    ax.set_ylabel("whole-process wall time (s)")
    if drawn:  # a run of no scaling instance (--only, --tools) draws an empty frame
        ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True
