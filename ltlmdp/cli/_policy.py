"""Policy files as ``check`` reads them beside a model: array or not, the automaton a
file records, and a policy's induced Markov chain for ``--policy`` with ``--prop`` /
``--props`` (shared by ``check`` and its property route)."""

from __future__ import annotations

import argparse

from ltlmdp.errors import AutomatonError

__all__ = ["is_array_policy", "array_policy_table", "policy_chain"]


def is_array_policy(path: str | None) -> bool:
    import os

    from checker.policies.format import ARRAY_SUFFIXES

    return path is not None and os.path.splitext(path)[1].lower() in ARRAY_SUFFIXES


def array_policy_table(path: str) -> tuple[int, list] | None:
    """``(initial, update)`` of the automaton an .npz policy names, or None (then the array is
    read against the translator's automaton; a file that cannot be read is the reader's to
    report)."""
    import zipfile

    import numpy as np

    if not path.lower().endswith(".npz"):
        return None
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            if "automaton_update" not in z.files or "automaton_initial" not in z.files:
                return None
            return int(z["automaton_initial"]), z["automaton_update"].tolist()
    except (OSError, ValueError, TypeError, KeyError, EOFError, AttributeError, zipfile.BadZipFile):
        return None


def _file_automaton(path: str):
    """The automaton a product policy, product controller or .npz policy file records (its
    transition table; no acceptance: only the memory matters for a property of the
    policy), or None when the file names none (a policy of the model, or an array over
    pairs without its automaton)."""
    import json

    from ltlmdp.automata.rabin import RabinAutomaton
    from ltlmdp.errors import PolicyError

    try:
        if path.lower().endswith(".npz"):
            table = array_policy_table(path)
            if table is None:
                return None
            import numpy as np

            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
                aps = [str(a) for a in z["automaton_aps"].tolist()]
            initial, update = table
        elif is_array_policy(path):
            return None
        else:
            with open(path, encoding="utf-8") as fh:
                data = json.load(fh)
            if not isinstance(data, dict) or data.get("kind") not in ("product", "product-controller"):
                return None
            aut = data["automaton"]
            aps, initial, update = [str(a) for a in aut["aps"]], int(aut["initial"]), aut["update"]
        return RabinAutomaton.from_table(aps, update, initial, [])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None     # (the policy reader reports what is wrong with the file)
    except AutomatonError as exc:
        raise PolicyError(f"the policy's automaton is not valid: {exc.message}", source=path) from None


def policy_chain(args: argparse.Namespace, model):
    """The induced Markov chain of ``--policy`` on *model* (``checker.induced_model``), for
    PRISM properties of the policy (``--prop``/``--props``): a policy of the model
    (memoryless, controller), or of the product with the automaton its file records
    (product policy, product controller, an .npz that names its automaton); an array over
    MDP states without an automaton is read over the model itself (one automaton state).
    ``chain.kind`` is the policy's kind."""
    import checker
    from ltlmdp.product import DEFAULT_PRODUCT_LIMIT, build_product

    aut = _file_automaton(args.policy)
    if aut is None:
        from checker.verify import _trivial_product

        product = _trivial_product(model)
    else:
        product = build_product(model, aut, limit=getattr(args, "state_limit", None)
                                or DEFAULT_PRODUCT_LIMIT)
    pol = checker.read_policy(args.policy, model=model, product=product,
                              kind=getattr(args, "policy_kind", None),
                              temperature=getattr(args, "temperature", None))
    return checker.induced_model(product, pol)
