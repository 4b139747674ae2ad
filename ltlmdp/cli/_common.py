"""Helpers shared by the subcommand modules: model arguments, limits, output files, JSON, progress,
and the shape of a command.

Every command that reads a model takes it through :func:`add_model_arguments`
(the MODEL forms and ``--deadlocks``) and :func:`load_model_arg`, so an option
about reading models is added in one place.

Every command is a function: its module's ``compute(args, console=None)`` returns exactly
what ``--json`` prints (the documented contract) and raises an exception for an error;
its ``run(args)`` is :func:`finish` of the same computation -- print the result (JSON or
the human report), then the exit code. ``ltlmdp campaign`` calls ``compute``. The exit
codes live here once: :func:`verdict` for those a result decides, :func:`failure` for
errors (:data:`EXIT_CODES` is their ``--help`` text). A :class:`Console` carries what a
command tells the person running it besides its result (progress, warnings).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from ltlmdp.errors import InconsistencyError, LtlmdpError, OutputError, ParameterError, StateLimitError
from ltlmdp.product import DEFAULT_PRODUCT_LIMIT
from ltlmdp.util import STDOUT, atomic_output, check_output_dir, check_output_path

__all__ = ["atomic_output", "print_json", "is_terminal", "Stages", "read_and_build",
           "add_model_arguments", "load_model_arg", "add_state_limit", "positive_int", "seed_int",
           "finite_float", "check_outputs", "write_output", "report_stream", "check_plot_dir",
           "make_plot_dir", "initial_note", "Console", "Outcome", "finish", "verdict", "failure",
           "one_line", "EXIT_UNEXPECTED",
           "EXIT_OK", "EXIT_NEGATIVE", "EXIT_BAD_INPUT", "EXIT_INCONSISTENT", "EXIT_CODES",
           "MODEL_HELP"]

EXIT_OK = 0
EXIT_NEGATIVE = 1
EXIT_BAD_INPUT = 2
EXIT_INCONSISTENT = 3
#: a campaign job whose command raised something that is no error of its input (a bug)
EXIT_UNEXPECTED = 70

#: the ``--help`` epilog of every command
EXIT_CODES = """exit codes:
  0  the answer was computed and printed
  1  a negative verdict: learn and demo gridworld when the learned policy does not
     reach probability 1 although Pmax = 1; campaign when a job failed (after its retry);
     check --prop/--props when a Boolean property is false
  2  bad input (a malformed model, formula, automaton, policy, property file or
     option, a limit exceeded, an output that cannot be written); one line on stderr
     says what and where. When only writing an output fails at the end, the result
     is printed first; check --props prints every property's line first when one of
     them could not be checked.
  3  internal inconsistency: two parts of the program that check each other
     disagree (e.g. a certified probability above Pmax); please report it"""

MODEL_HELP = ("model file (.drn, .drn.gz, .tra with .lab beside it, .json, a PRISM-language "
              ".prism/.nm/.pm file or a JANI .jani file, with --const for its undefined "
              "constants), example:NAME "
              "(a shipped example, e.g. example:grid5x5), or gridworld[:N] (the paper's "
              "N x N grid world, N >= 5, default 5)")
_GRIDWORLD = "gridworld"


def _int_at_least(low: int, text: str) -> int:
    what = "a positive integer" if low == 1 else f"an integer >= {low}"
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if v < low:
        raise argparse.ArgumentTypeError(f"expected {what}, got {v}")
    return v


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _int_at_least(1, text)


def seed_int(text: str) -> int:
    """argparse type: a random seed, an integer >= 0."""
    return _int_at_least(0, text)


def finite_float(text: str) -> float:
    """argparse type: a finite number (no inf, no nan)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def add_model_arguments(p: argparse.ArgumentParser, dest: str = "model",
                        metavar: str = "MODEL") -> None:
    """The positional MODEL argument and ``--deadlocks``, the same for every command."""
    p.add_argument(dest, metavar=metavar, help=MODEL_HELP)
    p.add_argument("--const", action="append", metavar="NAME=VALUE[,...]",
                   help="values of a PRISM or JANI model's undefined constants (and of a property "
                        "file's, with check --props), e.g. --const N=6,K=2 (repeatable; as "
                        "PRISM's -const)")
    p.add_argument("--deadlocks", choices=("error", "selfloop"), default=None,
                   help="states without choices: reject, or give them a self-loop (default: "
                        "reject in explicit model files, self-loop with a warning in PRISM "
                        "models, as PRISM and Storm do)")


def add_state_limit(p: argparse.ArgumentParser) -> None:
    """``--state-limit N`` on product states (the default protects a 24 GiB machine)."""
    p.add_argument("--state-limit", type=positive_int, default=DEFAULT_PRODUCT_LIMIT, metavar="N",
                   help="fail at once if the product (or a gridworld:N or PRISM model) would have more "
                        f"than N states (default {DEFAULT_PRODUCT_LIMIT:,})")


def load_model_arg(args: Any, dest: str = "model", stage: "Stages | None" = None,
                   constants: dict[str, str] | None = None,
                   terminal: Callable[[Any], Any] | None = None, rewards: bool = True,
                   console: "Console | None" = None) -> Any:
    """The model named by ``args.<dest>``: a file, ``example:NAME`` or ``gridworld[:N]``.

    A PRISM model gets ``args.const`` (or *constants*, when the caller has split them,
    e.g. between a model and a property file) and ``args.deadlocks`` (default:
    self-loops, and a warning through *console*, on stderr by default, that counts the
    deadlocks fixed); *stage* shows the build's progress when it shows anything.
    *terminal* is passed to :func:`ltlmdp.prism.read_prism` (states a PRISM model need
    not expand); with *rewards* False a PRISM model is built without its reward structures.
    """
    text = getattr(args, dest)
    if text == _GRIDWORLD or text.startswith(_GRIDWORLD + ":"):
        from ltlmdp.models.gridworld import gridworld

        size = text.partition(":")[2] if ":" in text else "5"
        try:
            n = int(size)
        except ValueError:
            raise ParameterError(f"gridworld size {size!r} is not an integer (expected "
                                 "gridworld:N with N >= 5)", source=text) from None
        if n < 5:
            raise ParameterError(f"gridworld size {n} (expected gridworld:N with N >= 5)",
                                 source=text)
        limit = getattr(args, "state_limit", None) or DEFAULT_PRODUCT_LIMIT
        if n * n > limit:
            raise StateLimitError(
                f"the {n} x {n} grid world has {n * n:,} states, more than the state limit of "
                f"{limit:,} states (raise it with --state-limit N)", source=text)
        return gridworld(n)
    from ltlmdp.io import LANGUAGES, load_model, model_format, resolve_path

    consts: dict[str, str] = {} if constants is None else constants
    if constants is None and getattr(args, "const", None) is not None:
        from ltlmdp.prism import parse_constant_values  # (loads only for PRISM)

        consts = parse_constant_values(args.const)
    deadlocks = getattr(args, "deadlocks", None)
    progress = None
    if stage is not None and stage.show:
        def progress(done: int, found: int) -> None:
            stage.status(f"read {text}: {done:,} of {found:,} states explored ...")
    model = load_model(text, deadlocks=deadlocks, constants=consts, progress=progress,
                       state_limit=getattr(args, "state_limit", None), terminal=terminal,
                       rewards=rewards)
    if model.deadlocks_fixed and deadlocks is None and model_format(resolve_path(text)) in LANGUAGES:
        if stage is not None:
            stage.done()
        n = len(model.deadlocks_fixed)
        (console or Console.terminal()).warn(
            f"{text}: {n:,} deadlock state{'s' if n > 1 else ''} (no enabled command) got a "
            "self-loop, labelled \"deadlock\"; --deadlocks error refuses them")
    return model


def initial_note(model: Any) -> str | None:
    """A line saying which initial state a result is for, when the model has several."""
    k = len(model.initial_states)
    if k == 1:
        return None
    where = f" {model.valuations.text(model.initial)}" if model.valuations is not None else ""
    return (f"note: the model has {k:,} initial states; the result is for the first, state "
            f"{model.initial}{where} (a product from all of them was built)")


def check_outputs(args: Any, files: tuple[str, ...] = ("policy_out",),
                  dirs: tuple[str, ...] = ()) -> None:
    """Fail at once (exit 2) if an output of *args* cannot be written, before any work."""
    for name in files:
        path = getattr(args, name, None)
        if path is not None:
            check_output_path(path, "--" + name.replace("_", "-") + " file")
    for name in dirs:
        path = getattr(args, name, None)
        if path is not None:
            check_output_dir(path, "--" + name.replace("_", "-") + " folder")
    if getattr(args, "json", False) and any(getattr(args, n, None) == STDOUT for n in files):
        raise ParameterError("--json and an output to standard output ('-') cannot share it "
                             "(expected a file name for the output)")


def check_plot_dir(folder: str | None, names: tuple[str, ...] = ()) -> None:
    """Fail at once (exit 2) unless *folder* can hold the plot files *names* (None: no plots).

    The folder may exist (as a folder) or will be created; each file in it must be
    writable or absent. Matplotlib must be installed.
    """
    if folder is None:
        return
    import importlib.util
    import os

    check_output_dir(folder, "--plot folder")
    for name in names:
        path = os.path.join(folder, name)
        if os.path.lexists(path):
            check_output_path(path, "plot file")
    if importlib.util.find_spec("matplotlib") is None:
        raise ParameterError("--plot needs matplotlib (pip install 'ltlmdp[plot]')")


def make_plot_dir(folder: str) -> None:
    """Create *folder* (and its parents) for plots; OutputError if the system refuses."""
    import os

    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the --plot folder: {exc.strerror or exc}",
                          source=folder) from None


def report_stream(args: Any, files: tuple[str, ...] = ("policy_out",)) -> bool:
    """Whether the human-readable report goes to stderr (an output file is ``-``, stdout)."""
    return any(getattr(args, n, None) == STDOUT for n in files)


def write_output(write: Callable[[], None], what: str) -> tuple[OutputError, str] | None:
    """Run *write* (after the work, before the report); an :class:`OutputError` is returned
    with *what* was not written, for :class:`Outcome` (the result is printed anyway, exit 2)."""
    try:
        write()
    except OutputError as exc:
        return exc, what
    return None


# ---------------------------------------------------------------- a command's shape
def _print_warning(text: str) -> None:
    print(f"ltlmdp: warning: {text}", file=sys.stderr)


def _log_warning(text: str) -> None:
    logging.getLogger("ltlmdp.cli").warning("%s", text)


@dataclass(frozen=True)
class Console:
    """What a command tells the person running it besides its result: *show* progress (a
    status line or a bar on stderr), *warn* a warning. ``ltlmdp CMD`` uses
    :meth:`terminal` (progress when stderr is a terminal, warnings on stderr); the default,
    a campaign job's, shows nothing and logs warnings (``ltlmdp.cli``)."""

    show: bool = False
    warn: Callable[[str], None] = field(default=_log_warning)

    @classmethod
    def terminal(cls) -> "Console":
        return cls(show=is_terminal(), warn=_print_warning)

    def stages(self, command: str, timings: dict[str, float]) -> "Stages":
        return Stages(command, timings, show=self.show)


@dataclass(frozen=True)
class Outcome:
    """What a command computed.

    *result* is exactly what ``--json`` prints (what ``compute`` returns); *report()* the
    human report (the text as written, newline included), sent to stderr with
    *report_to_stderr* (an output file is standard output); *unwritten* an output file
    that could not be written at the end (:func:`write_output`): the result is printed
    anyway and the exit code is 2.
    """

    result: Any
    report: Callable[[], str]
    report_to_stderr: bool = False
    unwritten: tuple[OutputError, str] | None = None

    def value(self) -> Any:
        """The result, or the :class:`OutputError` of an output that could not be written."""
        if self.unwritten is not None:
            raise self.unwritten[0]
        return self.result


def verdict(command: str, result: Any) -> tuple[int, str | None]:
    """The exit code a computed *result* gets, and a line for stderr to go with it.

    The rules of :data:`EXIT_CODES` that a result decides (errors, exit codes 2 and 3 in
    general, are exceptions: :func:`failure`):

    - ``check`` with PRISM properties: 2 when a property could not be checked (every
      property's line is printed first), else 1 when a Boolean property is false;
    - ``learn`` and ``demo gridworld``: 1 when Pmax = 1 and the learned policy does not
      reach probability 1;
    - ``campaign``: 1 when a job failed (after its retry);
    - 0 otherwise.
    """
    if command == "check" and isinstance(result, dict) and "properties" in result:
        props = result["properties"]
        failed = [p for p in props if "error" in p]
        if failed:
            n, nsup = len(props), sum(bool(p.get("not_supported")) for p in failed)
            return EXIT_BAD_INPUT, (f"ltlmdp: {len(failed)} of {n} propert{'y' if n == 1 else 'ies'} "
                                    "could not be checked" + (f" ({nsup} not supported)" if nsup else ""))
        if any(p.get("value") is False for p in props):
            return EXIT_NEGATIVE, None
    elif command in ("learn", "demo gridworld"):
        if not result["learned"]["probability_one"] and result["pmax"] >= 1:
            return EXIT_NEGATIVE, None
    elif command == "campaign":
        if not result["all_ok"]:
            return EXIT_NEGATIVE, None
    return EXIT_OK, None


def failure(exc: BaseException) -> tuple[int, str] | None:
    """The exit code and the one line on stderr of an error a command raised; None for an
    exception that is no error of the command's input (a bug: it propagates)."""
    if isinstance(exc, InconsistencyError):
        return EXIT_INCONSISTENT, f"ltlmdp: internal inconsistency: {one_line(exc)}"
    if isinstance(exc, LtlmdpError):
        return EXIT_BAD_INPUT, f"ltlmdp: {one_line(exc)}"
    if isinstance(exc, RecursionError):  # a last resort: the readers and the parser limit nesting
        return EXIT_BAD_INPUT, "ltlmdp: input nested too deeply (expected less deeply nested formulas or files)"
    if isinstance(exc, MemoryError):  # a last resort: sizes are checked before allocating where known
        return EXIT_BAD_INPUT, "ltlmdp: out of memory (expected a smaller input, or a lower --state-limit)"
    return None


def one_line(exc: BaseException) -> str:
    """The first line of an exception's message, its white space folded."""
    return " ".join(str(exc).split("\n")[0].split())


def finish(command: str, args: Any, outcome: Outcome) -> int:
    """Print *outcome* (its JSON with ``--json``, else its report) and return the exit code:
    2 when an output could not be written (after the result), else :func:`verdict`."""
    if getattr(args, "json", False):
        print_json(outcome.result)
    else:
        text = outcome.report()
        if text:
            (sys.stderr if outcome.report_to_stderr else sys.stdout).write(text)
    if outcome.unwritten is not None:
        exc, what = outcome.unwritten
        print(f"ltlmdp: {' '.join(str(exc).split())} ({what} was not written; the result is "
              "printed in full)", file=sys.stderr)
        return EXIT_BAD_INPUT
    code, line = verdict(command, outcome.result)
    if line is not None:
        print(line, file=sys.stderr)
    return code


def print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2, sort_keys=False)
    sys.stdout.write("\n")


def is_terminal() -> bool:
    return sys.stderr.isatty()


class Stages:
    """Times a command's phases into *timings*; on a terminal also shows the running one.

    ``with stages("product"):`` adds the phase's seconds to ``timings["product"]``;
    when stderr is a terminal a status line ``ltlmdp check: product ...`` is drawn
    there while the phase runs (:meth:`status` redraws it) and cleared when it ends.
    """

    def __init__(self, command: str, timings: dict[str, float], show: bool | None = None) -> None:
        self.command = command
        self.timings = timings
        self.show = is_terminal() if show is None else show
        self._width = 0

    @contextmanager
    def __call__(self, name: str, detail: str = "") -> Iterator[None]:
        self.status(f"{name}{detail} ...")
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0
            self.done()

    def status(self, text: str) -> None:
        if not self.show:
            return
        line = f"ltlmdp {self.command}: {text}"
        sys.stderr.write("\r" + line.ljust(self._width))
        sys.stderr.flush()
        self._width = max(self._width, len(line))

    def done(self) -> None:
        if self.show and self._width:
            sys.stderr.write("\r" + " " * self._width + "\r")
            sys.stderr.flush()
            self._width = 0


def read_and_build(stage: Stages, args: Any, automaton: Callable[..., Any], *,
                   model_aware: bool = False, rewards: bool = True,
                   console: Console | None = None) -> tuple[Any, Any, Any]:
    """``(model, automaton, product)`` for a command's ``args.model`` and ``automaton(args)``
    (``automaton(args, model)`` with *model_aware*), as the stages ``read``, ``translate``
    and ``product`` (limited to ``args.state_limit``); *rewards* and *console* as for
    :func:`load_model_arg`."""
    from ltlmdp.product import build_product

    with stage("read", f" {args.model}"):
        model = load_model_arg(args, stage=stage, rewards=rewards, console=console)
    with stage("translate"):
        aut = automaton(args, model) if model_aware else automaton(args)
    with stage("product", f" ({model.n_states:,} states x {aut.n_states} automaton states)"):
        prod = build_product(model, aut, limit=args.state_limit)
    return model, aut, prod
