"""``ltlmdp check``: maximal (or minimal) satisfaction probability of an LTL formula, and policies.

Reads a model (DRN, PRISM explicit, JSON, ``example:NAME``, ``gridworld[:N]``),
an LTL formula (``--ltl``) or a HOA automaton (``--hoa``), builds the product,
computes Pmax with sound bounds, an optimal policy when asked for one (written
with ``--policy-out``, after it is verified; its expected steps with
``--expected-steps``), and verifies a given policy
(``--policy``; its certificate is re-checked). ``--pmin`` reports
Pmin(φ) = 1 − Pmax(¬φ) instead. The JSON output (``--json``) is a stable
contract, described in ``docs/policies.md``. A contradiction between these
parts (a policy above Pmax, a certificate that does not re-check) is an
:class:`~ltlmdp.errors.InconsistencyError`, exit code 3.

The product is built from the formula's automaton with the smallest product bound
(generalized pairs allowed; plain pairs when a policy is written, so that it is
optimal and memoryless); ``automaton.form`` in the JSON says which.

PRISM properties (``--prop``, ``--props``) are checked by :mod:`ltlmdp.cli._props`.
"""

from __future__ import annotations

import argparse
import math

from ltlmdp.cli._common import (
    Console,
    Outcome,
    add_model_arguments,
    add_state_limit,
    check_outputs,
    finish,
    finite_float,
    initial_note,
    read_and_build,
    report_stream,
    write_output,
)
from ltlmdp.cli._policy import array_policy_table, is_array_policy
from ltlmdp.errors import AutomatonError, ParameterError

__all__ = ["register", "run", "compute"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "check", help="compute Pmax / Pmin of an LTL formula or PRISM properties, and verify policies",
        description="Maximal probability that the MDP satisfies an LTL formula (over all schedulers), "
                    "with sound bounds, an optimal policy, and verification of a given policy; or "
                    "PRISM properties (--prop, --props), one result line each.")
    add_model_arguments(p)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--ltl", metavar="FORMULA",
                     help="LTL formula in Spot syntax; a quoted atom that is no label of a PRISM "
                          "model is a PRISM expression over its variables, e.g. GF \"x=3 & y<2\"")
    src.add_argument("--hoa", metavar="FILE", help="deterministic Rabin automaton in HOA format")
    from ltlmdp.cli import _props  # --prop, --props, --property, --fair

    _props.add_arguments(p, src)
    p.add_argument("--policy", metavar="FILE",
                   help="verify this policy: JSON, or an array from RL code (.npy, .npz, .csv over "
                        "(MDP state, automaton state) pairs; see docs/policies.md); with --prop / "
                        "--props, check those properties of the policy (on its induced chain)")
    p.add_argument("--policy-kind", choices=("actions", "probabilities", "q"), default=None,
                   help="what an array policy holds: one local action per state, a probability per "
                        "action, or Q-values (the greedy policy, ties reported); integers default "
                        "to actions, an .npz file names its array")
    p.add_argument("--temperature", type=finite_float, default=None, metavar="T",
                   help="verify the softmax policy exp(Q/T) of a Q-table instead of its greedy one")
    p.add_argument("--policy-out", metavar="FILE",
                   help="write the optimal product policy (JSON; - for standard output, the "
                        "report then goes to stderr)")
    p.add_argument("--expected-steps", action="store_true",
                   help="also report the optimal policy's expected number of steps until it "
                        "enters an accepting end component (computes the optimal policy)")
    p.add_argument("--pmin", action="store_true",
                   help="report Pmin(φ) = 1 - Pmax(¬φ) (the policy then minimises φ)")
    add_state_limit(p)
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def _automaton(args, model, info: dict):
    """The automaton of ``--ltl`` (or ``--hoa``) the product is built from; its JSON entry
    goes to *info*.

    The choice is :func:`checker.automaton.choose_automaton`'s: Pmax needs no particular
    acceptance (generalized pairs allowed, the smallest product bound); an optimal
    memoryless policy (``--policy-out``) needs plain pairs, a product policy
    (``--policy``) the automaton it was written for (the one with its transition table),
    and an array over pairs without one the translator's numbering.
    """
    from checker.automaton import choose_automaton
    from ltlmdp.cli._automaton import describe, policy_automaton_table

    array = is_array_policy(args.policy)
    table = array_policy_table(args.policy) if array else policy_automaton_table(args.policy)
    plain = args.policy_out is not None or table is not None or array or args.policy == "-"
    if args.ltl is not None:
        from ltlmdp.logic import parse
        from ltlmdp.logic.ast import Not

        f = parse(args.ltl)
        if args.pmin:
            f = Not(f)
        c = choose_automaton(model, f, plain=plain, table=table,
                             pair_arrays=array and table is None)
        info.update(describe(c.form, c.automaton, c.candidates, c.bounds))
        return c.automaton
    from ltlmdp.automata.hoa import read_hoa_file

    if args.pmin:
        raise AutomatonError("--pmin needs --ltl (a HOA automaton cannot be negated here)")
    c = choose_automaton(model, read_hoa_file(args.hoa), plain=plain)
    info.update(describe(c.form, c.automaton))
    return c.automaton


def compute(args: argparse.Namespace, console: Console | None = None) -> dict:
    """What ``ltlmdp check ... --json`` prints (``docs/policies.md``; with ``--prop`` /
    ``--props`` ``docs/properties.md``); errors are exceptions."""
    return _outcome(args, console or Console()).value()


def run(args: argparse.Namespace) -> int:
    return finish("check", args, _outcome(args, Console.terminal()))


def _outcome(args: argparse.Namespace, console: Console) -> Outcome:
    from ltlmdp.cli import _props

    _props.check_options(args)
    if _props.wants_properties(args):
        return _props.outcome(args, console)
    check_outputs(args)
    if (args.policy_kind is not None or args.temperature is not None) and not args.policy:
        raise ParameterError("--policy-kind and --temperature describe a --policy file (expected "
                             "--policy FILE)")
    if args.temperature is not None and not args.temperature > 0:
        raise ParameterError(f"--temperature must be > 0, got {args.temperature}")
    if args.pmin and args.hoa is not None:
        raise AutomatonError("--pmin needs --ltl (a HOA automaton cannot be negated here)")
    timings: dict[str, float] = {}
    stage = console.stages("check", timings)
    aut_info: dict = {}
    # (an LTL query reads no rewards: a PRISM model is built without them, as Storm
    # builds only the reward models its properties name)
    model, aut, prod = read_and_build(stage, args, lambda a, m: _automaton(a, m, aut_info),
                                      model_aware=True, rewards=False, console=console)
    import checker  # after the model is built: its imports (scipy) add to the build's peak memory
    from checker.maxprob import accepting_ecs

    objective = "pmin" if args.pmin else "pmax"
    pol = None
    if args.policy:  # read (and so reject) a policy that does not belong before the solve
        with stage("read_policy"):
            pol = checker.read_policy(args.policy, model=model, product=prod, objective=objective,
                                      kind=args.policy_kind, temperature=args.temperature)
    with stage("mec", f" ({prod.mdp.n_states:,} product states)"):
        acc = accepting_ecs(prod)
    want_policy = bool(args.policy_out or args.expected_steps)
    with stage("solve"):
        r = checker.max_probability(prod, accepting=acc, policy=want_policy)
    if args.policy_out:  # the policy written as optimal is verified first
        with stage("verify_optimal"):
            own = checker.verify_policy(prod, r.policy)
            checker.require_within_pmax(own, r, "the optimal policy")
            if r.policy_optimal and not (own.probability_one == r.probability_one
                                         and abs(own.probability - r.pmax) <= 1e-9):
                from ltlmdp.errors import InconsistencyError

                raise InconsistencyError(f"the optimal policy is certified with probability "
                                         f"{own.probability:.12g}, not Pmax {r.pmax:.12g}")

    if args.pmin:
        value, lo, hi = 1.0 - r.pmax, 1.0 - r.upper, 1.0 - r.lower
        one, zero = r.probability_zero, r.probability_one
    else:
        value, lo, hi = r.pmax, r.lower, r.upper
        one, zero = r.probability_one, r.probability_zero
    key = objective
    out: dict = {
        key: value,
        f"{key}_bounds": [lo, hi],
        "probability_one": one,
        "probability_zero": zero,
        "automaton": aut_info,
        "product": prod.summary(),
        "accepting_states": int(r.accepting.sum()),
        "policy_iterations": r.iterations,
        "method": r.method,
        "exact": r.exact,
        "initial_states": len(model.initial_states),
        "initial_state": int(model.initial),
    }
    if args.expected_steps:
        out["expected_steps"] = None if math.isinf(r.expected_steps) else r.expected_steps
    if args.pmin:
        out["pmax_negation"] = r.pmax
    if pol is not None:
        with stage("verify"):
            ver = checker.verify_policy(prod, pol)
            checker.require_within_pmax(ver, r, f"the policy {args.policy}")
            checker.require_recheck(model, prod.automaton, pol, ver.certificate,
                                    f"the policy {args.policy}")
        p = ver.probability
        cert = ver.certificate.to_json()
        if args.pmin:  # the policy's probability of φ, from that of ¬φ
            p = 1.0 - p
        out["policy"] = {
            "probability": p,
            "probability_one": ver.probability_zero if args.pmin else ver.probability_one,
            "probability_zero": ver.probability_one if args.pmin else ver.probability_zero,
            "optimal": abs(ver.probability - r.pmax) <= 1e-9,
            **ver.details,
            "certificate": cert,
        }
        if args.pmin:
            out["policy"]["certificate_is_for"] = "negation"
    failed = None
    if args.policy_out:
        with stage("write_policy"):
            failed = write_output(lambda: checker.write_policy(
                args.policy_out, r.policy, product=prod, objective=objective), "the policy")
    out["timings"] = timings

    def report() -> str:
        what = "Pmin" if args.pmin else "Pmax"
        formula = args.ltl if args.ltl is not None else f"automaton {args.hoa}"
        note = initial_note(model)
        lines = ([note] if note else []) + [
            f"{what}[{formula}] = {value:.12g}  (bounds [{lo:.12g}, {hi:.12g}]"
            f"{'; exactly 1 by graph' if one else '; exactly 0 by graph' if zero else ''})",
            f"automaton: {aut.n_states} states, {aut.n_pairs} pair(s) ({aut_info['form']}"
            f"{', generalized pairs' if aut.is_generalized and aut_info['form'] != 'generalized' else ''}"
            "); product: "
            f"{prod.n_states} states, {prod.mdp.n_choices} choices, "
            f"{prod.mdp.n_transitions} transitions"]
        if args.expected_steps and not math.isinf(r.expected_steps):
            lines.append(f"expected steps of the optimal policy until an accepting end component: "
                         f"{r.expected_steps:.6g}")
        if "policy" in out:
            pp = out["policy"]
            lines.append(f"policy {args.policy} ({pp['kind']}): probability {pp['probability']:.12g}"
                         f"{' (exactly 1)' if pp['probability_one'] else ' (exactly 0)' if pp['probability_zero'] else ''}"
                         f", {len(pp['certificate']['bsccs'])} reachable BSCC(s); certificate re-checked")
            if pp.get("ties"):
                t = pp["ties"]
                lines.append(f"greedy ties: {t['states']} state(s) with a tied maximum, {t['reachable']} "
                             "of them reached" + (f", first {tuple(t['first'])}" if t["first"] else "")
                             + " (resolved by the first maximiser)")
        if args.policy_out and not failed and args.policy_out != "-":
            lines.append(f"optimal policy written to {args.policy_out}")
        lines.append("time: " + ", ".join(f"{k} {v:.3f}s" for k, v in timings.items()))
        return "\n".join(lines) + "\n"

    return Outcome(out, report, report_stream(args), failed)
