"""Helpers shared by the subcommand modules: output files, JSON, progress."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from ltlmdp.util import atomic_output

__all__ = ["atomic_output", "print_json", "is_terminal", "Stages", "read_and_build"]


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


def read_and_build(stage: Stages, args: Any, automaton: Callable[[Any], Any]) -> tuple[Any, Any, Any]:
    """``(model, automaton, product)`` for a command's ``args.model`` and ``automaton(args)``,
    as the stages ``read``, ``translate`` and ``product``."""
    from ltlmdp.io import load_model
    from ltlmdp.product import build_product

    with stage("read", f" {args.model}"):
        model = load_model(args.model)
    with stage("translate"):
        aut = automaton(args)
    with stage("product", f" ({model.n_states:,} states x {aut.n_states} automaton states)"):
        prod = build_product(model, aut)
    return model, aut, prod
