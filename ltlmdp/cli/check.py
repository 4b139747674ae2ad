"""``ltlmdp check``: maximal (or minimal) satisfaction probability of an LTL formula, and policies.

Reads a model (DRN, PRISM explicit, JSON), an LTL formula (``--ltl``) or a HOA
automaton (``--hoa``), builds the product, computes Pmax with sound bounds and
an optimal policy (written with ``--policy-out``), and verifies a given policy
(``--policy``). ``--pmin`` reports Pmin(φ) = 1 − Pmax(¬φ) instead. The JSON
output (``--json``) is a stable contract, described in ``docs/policies.md``.
"""

from __future__ import annotations

import argparse
import math

from ltlmdp.cli._common import Stages, print_json, read_and_build
from ltlmdp.errors import AutomatonError

__all__ = ["register", "run"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "check", help="compute Pmax / Pmin of an LTL formula and verify policies",
        description="Maximal probability that the MDP satisfies an LTL formula (over all schedulers), "
                    "with sound bounds, an optimal policy, and verification of a given policy.")
    p.add_argument("model", help="model file (.drn, .drn.gz, .tra, .json)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--ltl", metavar="FORMULA", help="LTL formula in Spot syntax")
    src.add_argument("--hoa", metavar="FILE", help="deterministic Rabin automaton in HOA format")
    p.add_argument("--policy", metavar="FILE", help="verify this policy (JSON, see docs/policies.md)")
    p.add_argument("--policy-out", metavar="FILE", help="write the optimal product policy (JSON)")
    p.add_argument("--pmin", action="store_true",
                   help="report Pmin(φ) = 1 - Pmax(¬φ) (the policy then minimises φ)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def _automaton(args):
    if args.ltl is not None:
        from ltlmdp.automata.translate import translate
        from ltlmdp.logic import parse
        from ltlmdp.logic.ast import Not

        f = parse(args.ltl)
        if args.pmin:
            f = Not(f)
        return translate(f, degeneralize=True)
    from ltlmdp.automata.hoa import read_hoa_file

    if args.pmin:
        raise AutomatonError("--pmin needs --ltl (a HOA automaton cannot be negated here)")
    aut = read_hoa_file(args.hoa)
    if any(len(p.inf) > 1 for p in aut.pairs):
        aut = aut.degeneralize()
    return aut


def run(args: argparse.Namespace) -> int:
    from checker import max_probability, read_policy, verify_policy, write_policy
    from checker.maxprob import accepting_ecs

    timings: dict[str, float] = {}
    stage = Stages("check", timings)
    model, aut, prod = read_and_build(stage, args, _automaton)
    with stage("mec", f" ({prod.mdp.n_states:,} product states)"):
        acc = accepting_ecs(prod)
    with stage("solve"):
        r = max_probability(prod, accepting=acc)

    if args.pmin:
        value, lo, hi = 1.0 - r.pmax, 1.0 - r.upper, 1.0 - r.lower
        one, zero = r.probability_zero, r.probability_one
    else:
        value, lo, hi = r.pmax, r.lower, r.upper
        one, zero = r.probability_one, r.probability_zero
    key = "pmin" if args.pmin else "pmax"
    out: dict = {
        key: value,
        f"{key}_bounds": [lo, hi],
        "probability_one": one,
        "probability_zero": zero,
        "expected_steps": None if math.isinf(r.expected_steps) else r.expected_steps,
        "automaton": {"states": aut.n_states, "pairs": aut.n_pairs, "aps": list(aut.aps)},
        "product": prod.summary(),
        "accepting_states": int(r.accepting.sum()),
        "policy_iterations": r.iterations,
    }
    if args.pmin:
        out["pmax_negation"] = r.pmax
    if args.policy_out:
        with stage("write_policy"):
            write_policy(args.policy_out, r.policy, product=prod)
    if args.policy:
        with stage("verify"):
            pol = read_policy(args.policy, model=model, product=prod)
            ver = verify_policy(prod, pol)
        p = ver.probability
        cert = ver.certificate.to_json()
        if args.pmin:  # the policy's probability of φ, from that of ¬φ
            p = 1.0 - p
        out["policy"] = {
            "probability": p,
            "probability_one": ver.probability_zero if args.pmin else ver.probability_one,
            "probability_zero": ver.probability_one if args.pmin else ver.probability_zero,
            "optimal": abs(ver.probability - r.pmax) <= 1e-9,
            "certificate": cert,
        }
        if args.pmin:
            out["policy"]["certificate_is_for"] = "negation"
    out["timings"] = timings
    if args.json:
        print_json(out)
        return 0
    what = "Pmin" if args.pmin else "Pmax"
    formula = args.ltl if args.ltl is not None else f"automaton {args.hoa}"
    print(f"{what}[{formula}] = {value:.12g}  (bounds [{lo:.12g}, {hi:.12g}]"
          f"{'; exactly 1 by graph' if one else '; exactly 0 by graph' if zero else ''})")
    print(f"automaton: {aut.n_states} states, {aut.n_pairs} pair(s); product: "
          f"{prod.n_states} states, {prod.mdp.n_choices} choices, {prod.mdp.n_transitions} transitions")
    if not math.isinf(r.expected_steps):
        print(f"expected steps of the optimal policy until an accepting end component: "
              f"{r.expected_steps:.6g}")
    if "policy" in out:
        pp = out["policy"]
        print(f"policy {args.policy}: probability {pp['probability']:.12g}"
              f"{' (exactly 1)' if pp['probability_one'] else ' (exactly 0)' if pp['probability_zero'] else ''}"
              f", {len(cert['bsccs'])} reachable BSCC(s)")
    if args.policy_out:
        print(f"optimal policy written to {args.policy_out}")
    print("time: " + ", ".join(f"{k} {v:.3f}s" for k, v in timings.items()))
    return 0
