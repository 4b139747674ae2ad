"""The ``automaton`` entry of a command's JSON output, and the automaton a product
policy file records.

Which automaton a product is built from is the checker's rule,
:func:`checker.automaton.choose_automaton` (the smallest product bound among the
formula's automata, plain pairs when a policy needs them, the automaton a policy file
was written for); this module only formats the choice and reads the table a product
policy file names.
"""

from __future__ import annotations

import json
from typing import Any

from ltlmdp.automata.rabin import RabinAutomaton

__all__ = ["describe", "policy_automaton_table"]


def describe(name: str, aut: RabinAutomaton, automata: dict[str, RabinAutomaton] | None = None,
             bounds: dict[str, int] | None = None) -> dict[str, Any]:
    """The ``automaton`` entry of a command's JSON output."""
    out: dict[str, Any] = {"states": aut.n_states, "pairs": aut.n_pairs, "aps": list(aut.aps),
                           "form": name, "generalized": aut.is_generalized}
    if bounds is not None:
        out["product_bound"] = bounds[name]
    if automata is not None:
        out["candidates"] = {k: {"states": a.n_states, "pairs": a.n_pairs,
                                 **({"product_bound": bounds[k]} if bounds else {})}
                             for k, a in automata.items()}
    return out


def policy_automaton_table(path: str | None) -> tuple[int, list] | None:
    """``(initial, update)`` of the automaton a product policy (or product controller) file
    was written for, or ``None`` if *path* is not one (or cannot be read: the policy reader
    reports that)."""
    if path is None:
        return None
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
        if data.get("kind") not in ("product", "product-controller"):
            return None
        aut = data["automaton"]
        return int(aut["initial"]), aut["update"]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
