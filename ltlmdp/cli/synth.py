"""``ltlmdp synth``: the paper's synthesis (Rabin-weighted discounted reward), certified.

Reads a model and an LTL formula (``--ltl``) or a HOA automaton (``--hoa``),
builds the product, solves the discounted problem of every Rabin pair
(``--method lp|pi|vi``), certifies each optimal policy with the checker, and,
unless ``--no-search``, tries the (γ, w_B) schedule of Theorem 1 until the
scheme's certified probability equals Pmax. Defaults follow the paper's grid
world: w_G = 500, w_B = −500, γ = 0.98 for the first step.

The output always shows the scheme's own certified probability, Pmax, the gap
and whether Pmax was reached; the checker's optimal policy is mentioned beside
it and never reported as the scheme's. ``--policy-out`` writes the *scheme's*
product policy (the checker's JSON policy format).

JSON (``--json``) keys: ``method``, ``pair``, ``gamma``, ``w_good``, ``w_bad``,
``certified_probability``, ``probability_one``, ``probability_zero``, ``pmax``,
``pmax_probability_one``, ``gap``, ``reached``, ``checker_probability``,
``degeneralized``, ``product_states``, ``seconds``, ``pairs`` (each with
``index``, ``gamma``, ``w_good``, ``w_bad``, ``value_initial``,
``certified_probability``, ``probability_one``, ``solver``), ``search`` (every
step tried: ``gamma``, ``w_bad``, ``best_pair``, ``certified_probability``,
``probability_one``, ``reached``, ``pairs``), ``automaton``, ``certificate`` (the
checker's certificate of the scheme's policy), ``timings``.
"""

from __future__ import annotations

import argparse

from ltlmdp.cli._common import Stages, print_json, read_and_build

__all__ = ["register", "run"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "synth", help="synthesize a policy by the paper's Rabin-weighted discounted reward",
        description="Synthesize a policy by maximising the Rabin-weighted discounted reward of "
                    "each acceptance pair (Sadigh et al. 2014), certify it with the checker, and "
                    "compare its probability with Pmax.")
    p.add_argument("model", help="model file (.drn, .drn.gz, .tra, .json)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--ltl", metavar="FORMULA", help="LTL formula in Spot syntax")
    src.add_argument("--hoa", metavar="FILE", help="deterministic Rabin automaton in HOA format")
    p.add_argument("--method", choices=("lp", "pi", "vi"), default="pi",
                   help="discounted solver: linear program (cvxpy), policy or value iteration "
                        "(default: pi)")
    p.add_argument("--solver", default="CLARABEL", help="cvxpy solver for --method lp (default: CLARABEL)")
    p.add_argument("--gamma", type=float, default=0.98, help="discount factor of the first step (0.98)")
    p.add_argument("--w-good", type=float, default=500.0, help="reward w_G on G states (500)")
    p.add_argument("--w-bad", type=float, default=-500.0, help="reward w_B on B states (-500)")
    p.add_argument("--no-search", action="store_true",
                   help="only the first (gamma, w_B); no Theorem 1 search")
    p.add_argument("--policy-out", metavar="FILE", help="write the scheme's product policy (JSON)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def _automaton(args):
    if args.ltl is not None:
        from ltlmdp.automata.translate import translate

        return translate(args.ltl, degeneralize=True)
    from ltlmdp.automata.hoa import read_hoa_file

    return read_hoa_file(args.hoa)


def run(args: argparse.Namespace) -> int:
    from synth.rabin_reward import synthesize

    timings: dict[str, float] = {}
    stage = Stages("synth", timings)
    _model, _aut, prod = read_and_build(stage, args, _automaton)
    opts = {"solver": args.solver} if args.method == "lp" else {}

    def progress(k: int, total: int, gamma: float, w_bad: float) -> None:
        stage.status(f"synthesize ({prod.mdp.n_states:,} product states, {args.method}): "
                     f"step {k} of at most {total}, gamma={gamma:g}, w_B={w_bad:g} ...")

    with stage("synthesize"):
        r = synthesize(prod, method=args.method, gamma=args.gamma, w_good=args.w_good,
                       w_bad=args.w_bad, search=not args.no_search, progress=progress, **opts)
    if args.policy_out:
        from checker import write_policy

        write_policy(args.policy_out, r.policy, product=r.product)
    out = r.to_dict()
    out["automaton"] = {"states": r.product.automaton.n_states, "pairs": r.product.automaton.n_pairs,
                        "aps": list(r.product.automaton.aps)}
    out["certificate"] = r.certificate.to_json()
    out["timings"] = timings
    if args.json:
        print_json(out)
        return 0
    formula = args.ltl if args.ltl is not None else f"automaton {args.hoa}"
    exact = " (exactly 1 by graph)" if r.probability_one else ""
    print(f"scheme ({args.method}, pair {r.pair}, gamma={r.gamma:g}, w_G={r.w_good:g}, "
          f"w_B={r.w_bad:g}): certified probability {r.certified_probability:.12g}{exact}")
    print(f"Pmax[{formula}] = {r.pmax:.12g}{' (exactly 1 by graph)' if r.pmax_probability_one else ''}"
          f"; gap {r.gap:.3g}; {'Pmax reached' if r.reached else 'Pmax NOT reached by the scheme'}")
    if not r.reached:
        print(f"the checker's optimal policy (not the scheme's) attains {r.checker_probability:.12g}; "
              "`ltlmdp check --policy-out` writes it")
    print(f"search: {len(r.search)} step(s) tried: " + ", ".join(
        f"(gamma={s.gamma:g}, w_B={s.w_bad:g}) -> {s.certified_probability:.6g}" for s in r.search))
    print(f"product: {r.product.n_states} states, {r.product.mdp.n_choices} choices"
          f"{'; automaton degeneralized' if r.degeneralized else ''}")
    if args.policy_out:
        print(f"scheme's policy written to {args.policy_out}")
    print("time: " + ", ".join(f"{k} {v:.3f}s" for k, v in timings.items()))
    return 0
