"""``ltlmdp learn``: learn a controller by simulation and certify it exactly.

``--method`` picks the learner: ``algorithm1`` (the paper's, :mod:`synth.learning`)
or a Q-learner of :mod:`synth.qlearning` (``q-rabin``, ``q-limit-reach``,
``q-two-discount``).

The model's probabilities are used only to simulate it (the learner sees
sampled successors) and, at the end, to verify the learned policy exactly
with ``checker.verify_policy`` on the plain product (no training resets); the
certificate is re-checked, and a learned policy certified above Pmax is an
internal inconsistency (exit code 3). Beside the certified probability the output
gives the learned policy's exact discounted return for the learner's own reward and
discount (``learned.discounted_return``, :func:`synth.qlearning.own_return`).

``MODEL`` takes the forms of every command (a file, a PRISM model with ``--const``,
``example:NAME``, ``gridworld[:N]``). Without ``--seed`` a seed is drawn and reported, so that
every run can be repeated. An unsatisfiable formula (an automaton without
Rabin pairs) gives Pmax 0 and nothing to learn (``pair`` null).

The JSON output (``--json``, what :func:`compute` returns) is documented in
``docs/learn.md``. Exit code 1 when Pmax = 1 and the learned policy does not reach
probability 1 (:func:`ltlmdp.cli._common.verdict`).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ltlmdp.cli._common import (
    Console,
    Outcome,
    add_model_arguments,
    add_state_limit,
    check_outputs,
    finish,
    finite_float,
    initial_note,
    load_model_arg,
    positive_int,
    report_stream,
    seed_int,
    write_output,
)
from ltlmdp.errors import ParameterError, StateLimitError
from ltlmdp.mdp import MDP

if TYPE_CHECKING:
    from ltlmdp.automata.rabin import RabinAutomaton

__all__ = ["register", "run", "compute", "load_automaton_args", "learn_and_certify", "progress_bar",
           "add_learning_args", "check_learning_args", "EXPLORATIONS", "METHODS"]

EXPLORATIONS = ("random", "epsilon", "rmax")
#: the learners of ``learn --method``
METHODS = ("algorithm1", "q-rabin", "q-limit-reach", "q-two-discount")
#: the discount of each learner when --gamma is not given
DEFAULT_GAMMA = {"algorithm1": 0.98, "q-rabin": 0.98, "q-limit-reach": 0.9999, "q-two-discount": 0.9999}


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "learn", help="learn a controller by simulation (Algorithm 1 or Q-learning) and certify it",
        description="Learn a policy for MODEL and an LTL property with unknown transition\n"
                    "probabilities -- by Algorithm 1 of Sadigh et al. 2014 (model-based TD learning,\n"
                    "the default) or by Q-learning (--method) -- then verify the learned policy\n"
                    "exactly on the true model.")
    add_model_arguments(p)
    spec = p.add_mutually_exclusive_group(required=True)
    spec.add_argument("--ltl", metavar="F", help="LTL formula (Spot syntax)")
    spec.add_argument("--hoa", metavar="FILE", help="deterministic Rabin automaton in HOA format")
    p.add_argument("--method", choices=METHODS, default="algorithm1",
                   help="the learner: algorithm1 (the paper's, model-based TD learning), q-rabin "
                        "(Q-learning with the paper's Rabin-weighted reward), q-limit-reach (Q-learning "
                        "of the reachability reduction of Hahn et al. 2019), q-two-discount (Q-learning "
                        "with the two discounts of Bozkurt et al. 2020); see docs/learn.md")
    add_learning_args(p)
    p.add_argument("--lr", type=finite_float, default=0.1,
                   help="step size of the q-* learners, in (0, 1] (default 0.1)")
    p.add_argument("--zeta", type=finite_float, default=0.99,
                   help="q-limit-reach: probability of going on at an accepting state, in (0, 1) "
                        "(default 0.99)")
    p.add_argument("--gamma-b", type=finite_float, default=0.99,
                   help="q-two-discount: the discount of accepting states, in (0, --gamma) "
                        "(default 0.99)")
    p.add_argument("--pair", type=int, default=None,
                   help="learn for this Rabin pair only (default: algorithm1 and q-rabin learn every "
                        "pair and keep the best; q-limit-reach and q-two-discount commit to any pair)")
    add_state_limit(p)
    p.add_argument("--json", action="store_true", help="print the JSON result on stdout (docs/learn.md)")
    p.add_argument("--policy-out", metavar="FILE",
                   help="write the learned policy as JSON: a product policy, or for q-limit-reach "
                        "and q-two-discount a product controller (memory: the mode); - for "
                        "standard output, the report then goes to stderr")
    p.set_defaults(func=run)


def add_learning_args(p: argparse.ArgumentParser, *, episodes: int = 600, steps: int = 200) -> None:
    """The learning options shared by ``learn`` and ``demo``."""
    p.add_argument("--episodes", type=positive_int, default=episodes, help=f"trials (default {episodes})")
    p.add_argument("--steps", type=positive_int, default=steps,
                   help=f"steps per trial; a Rabin reset ends each trial (default {steps})")
    p.add_argument("--explore", choices=EXPLORATIONS, default="random",
                   help="exploration function: random (the paper's), epsilon-greedy, or "
                        "rmax (explore the unknown)")
    p.add_argument("--epsilon", type=finite_float, default=0.1,
                   help="epsilon of --explore epsilon, in [0, 1] (default 0.1)")
    p.add_argument("--rmax-threshold", type=positive_int, default=20,
                   help="samples per action before rmax treats it as known")
    p.add_argument("--alpha", type=finite_float, default=None,
                   help="Algorithm 1: the paper's learning rate alpha (weight of the old utility), "
                        "in [0, 1) (default 0.1)")
    p.add_argument("--gamma", type=finite_float, default=None,
                   help="discount factor, in (0, 1) (default 0.98; q-limit-reach: 0.9999, and 1 is "
                        "allowed; q-two-discount: 0.9999, the discount of non-accepting states)")
    p.add_argument("--w-good", type=finite_float, default=500.0, help="reward on G, > 0 (default 500)")
    p.add_argument("--w-bad", type=finite_float, default=-500.0, help="reward on B, < 0 (default -500)")
    p.add_argument("--eval-every", type=positive_int, default=None, metavar="K",
                   help="certify the greedy policy every K steps (learning curve)")
    p.add_argument("--sweep-every", type=positive_int, default=None, metavar="K",
                   help="every K steps apply 50 planning sweeps of the update rule to all seen "
                        "product states (not in the paper; helps greedy exploration)")
    p.add_argument("--seed", type=seed_int, default=None,
                   help="random seed, an integer >= 0 (default: drawn at random and reported)")


def check_learning_args(args: argparse.Namespace) -> None:
    """ParameterError for learning parameters out of range (as ``synth`` checks its own);
    draws and stores a seed when none was given."""
    if getattr(args, "_learning_checked", False):  # resolved once; the defaults are filled in
        return
    method = getattr(args, "method", "algorithm1")
    q_method = method != "algorithm1"
    if q_method:
        given = [opt for opt, bad in (("--alpha", args.alpha is not None),
                                      ("--sweep-every", args.sweep_every is not None),
                                      ("--explore rmax", args.explore == "rmax")) if bad]
        if given:
            raise ParameterError(f"{', '.join(given)} {'is' if len(given) == 1 else 'are'} for "
                                 f"--method algorithm1, not {method} (its step size is --lr)")
        if not 0.0 < args.lr <= 1.0:
            raise ParameterError(f"--lr must be in (0, 1], got {args.lr}")
    if args.alpha is None:
        args.alpha = 0.1
    if args.gamma is None:
        args.gamma = DEFAULT_GAMMA[method]
    if not 0.0 <= args.alpha < 1.0:
        raise ParameterError(f"--alpha must be in [0, 1), got {args.alpha}")
    from synth.discounted import check_discount

    try:   # (the one rule for a discount; q-limit-reach allows 1)
        check_discount(args.gamma, closed=method == "q-limit-reach")
    except ParameterError as exc:
        raise ParameterError(f"--gamma: {exc}") from None
    if method == "q-limit-reach" and not 0.0 < args.zeta < 1.0:
        raise ParameterError(f"--zeta must be in (0, 1), got {args.zeta}")
    if method == "q-two-discount" and not 0.0 < args.gamma_b < args.gamma:
        raise ParameterError(f"--gamma-b must be in (0, --gamma), got {args.gamma_b} with "
                             f"--gamma {args.gamma}")
    if not 0.0 <= args.epsilon <= 1.0:
        raise ParameterError(f"--epsilon must be in [0, 1], got {args.epsilon}")
    if not args.w_bad < 0.0 < args.w_good:
        raise ParameterError(f"rewards need --w-bad < 0 < --w-good, got w_good={args.w_good}, "
                             f"w_bad={args.w_bad}")
    if getattr(args, "pair", None) is not None and args.pair < 0:
        raise ParameterError(f"--pair must be >= 0, got {args.pair}")
    if args.seed is None:
        import secrets

        args.seed = secrets.randbelow(2 ** 31)
    args._learning_checked = True


def load_automaton_args(model, ltl: str | None, hoa: str | None) -> RabinAutomaton:
    """The automaton of ``--ltl`` or ``--hoa`` that the learners use: the checker's rule
    (:func:`checker.choose_automaton`) for tables over (MDP state, automaton state)
    pairs, as the Gymnasium environment and ``check --policy`` with an array file use."""
    from checker import choose_automaton

    if ltl is not None:
        spec = ltl
    else:
        from ltlmdp.automata.hoa import read_hoa_file

        spec = read_hoa_file(hoa)
    return choose_automaton(model, spec, pair_arrays=True).automaton


def progress_bar(label: str = "learning", show: bool = True) -> Callable[[int, int], None] | None:
    """A progress callback drawing a bar on stderr, or None unless *show*."""
    if not show:
        return None
    t0 = time.perf_counter()

    def show(step: int, total: int) -> None:
        frac = step / total if total else 1.0
        bar = "#" * int(30 * frac)
        el = time.perf_counter() - t0
        sys.stderr.write(f"\r{label} [{bar:<30}] {step}/{total} {el:5.1f}s")
        if step >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


# --------------------------------------------------------------------- core
def learn_and_certify(model: MDP, automaton: RabinAutomaton, args: argparse.Namespace,
                      *, pairs: list[int] | None = None, console: Console | None = None) -> dict:
    """Learn for each pair, certify, keep the best; returns the JSON dict and internals
    (progress bars through *console*)."""
    import checker
    from synth.env import MDPSimulator, ProductEnv
    from synth.learning import (
        EpsilonGreedy,
        PolicyCertifier,
        RandomExploration,
        RMaxExploration,
        learn,
        product_policy,
    )

    given_pairs = pairs
    show = console is not None and console.show
    check_learning_args(args)
    limit = getattr(args, "state_limit", None)
    if limit is not None and model.n_states * automaton.n_states > limit:
        raise StateLimitError(
            f"the learner keeps values per (state, automaton state): {model.n_states:,} x "
            f"{automaton.n_states} = {model.n_states * automaton.n_states:,} pairs, more than "
            f"the state limit of {limit:,} states (raise it with --state-limit N)")
    cert = PolicyCertifier(model, automaton, limit=limit)
    product = cert.product
    mp = checker.max_probability(product)
    if pairs is None:
        pairs = list(range(automaton.n_pairs))
    for i in pairs:
        if not 0 <= i < automaton.n_pairs:
            raise ParameterError(f"--pair {i} out of range (the automaton has {automaton.n_pairs} "
                                 "pair(s))")
    method = getattr(args, "method", "algorithm1")
    q_method = method != "algorithm1"
    settings = {"episodes": args.episodes, "steps": args.steps, "explore": args.explore,
                "alpha": None if q_method else args.alpha, "gamma": args.gamma,
                "w_good": args.w_good, "w_bad": args.w_bad, "sweep_every": args.sweep_every,
                "seed": args.seed, "method": method,
                "lr": args.lr if q_method else None,
                "zeta": args.zeta if method == "q-limit-reach" else None,
                "gamma_b": args.gamma_b if method == "q-two-discount" else None}
    if not pairs:  # no run is accepted: Pmax = 0 and every policy is optimal
        ver = checker.verify_policy(product, mp.policy)
        out = {
            "model": {"states": model.n_states, "choices": model.n_choices},
            "automaton": {"states": automaton.n_states, "pairs": 0},
            "product": product.summary(), "pmax": float(mp.pmax), "pair": None,
            "learned": {"certified_probability": float(ver.probability),
                        "probability_one": bool(ver.probability_one), "steps": 0, "seconds": 0.0,
                        "steps_per_second": 0.0, "resets_violation": 0, "resets_periodic": 0,
                        "discounted_return": None},
            "pairs": [], "curve": [], "settings": settings, "method": method,
        }
        return {"json": out, "result": None, "product": product, "policy": mp.policy,
                "pmax_result": mp, "verification": ver}
    runs = []
    modes = method in ("q-limit-reach", "q-two-discount")
    if q_method:
        from synth.qlearning import QCertifier, q_learn

        qcert = QCertifier(model, automaton, product=product)
        # the mode learners commit to any pair at once (or to --pair only)
        todo = [None if given_pairs is None else given_pairs[0]] if modes else pairs
        for i in todo:
            label = "learning" if len(todo) == 1 else f"pair {i}"
            res = q_learn(model, automaton, method=method, pair=i, episodes=args.episodes,
                          steps_per_episode=args.steps, lr=args.lr, gamma=args.gamma,
                          w_good=args.w_good, w_bad=args.w_bad, zeta=args.zeta, gamma_b=args.gamma_b,
                          explore=args.explore, epsilon=args.epsilon, evaluate=qcert,
                          evaluate_every=args.eval_every, progress=progress_bar(label, show), seed=args.seed)
            runs.append((i, res))
    else:
        for i in pairs:
            explore = {"random": lambda: RandomExploration(),
                       "epsilon": lambda: EpsilonGreedy(args.epsilon),
                       "rmax": lambda: RMaxExploration(args.rmax_threshold)}[args.explore]()
            env = ProductEnv(MDPSimulator(model), automaton)
            label = "learning" if len(pairs) == 1 else f"pair {i}"
            res = learn(env, episodes=args.episodes, steps_per_episode=args.steps, gamma=args.gamma,
                        w_good=args.w_good, w_bad=args.w_bad, pair=i, alpha=args.alpha, explore=explore,
                        evaluate=cert, evaluate_every=args.eval_every, progress=progress_bar(label, show),
                        sweep_every=args.sweep_every, sweeps=50, seed=args.seed)
            runs.append((i, res))

    def last(res):
        c = res.curve[-1]
        return (c[1], c[2]) if isinstance(c, tuple) else (c.probability, c.probability_one)

    best_i, best = max(runs, key=lambda r: (last(r[1])[1], last(r[1])[0]))
    final_p, final_one = last(best)
    policy = qcert.policy(best) if q_method else product_policy(best.policy, product)
    from synth.qlearning import own_return

    # the learner's own objective, exactly, beside the certified probability (docs/learn.md)
    extra = ({"zeta": args.zeta} if method == "q-limit-reach" else
             {"gamma_b": args.gamma_b} if method == "q-two-discount" else
             {"w_good": args.w_good, "w_bad": args.w_bad})
    spec = own_return(method, product, gamma=args.gamma, pair=best_i,
                      pairs=tuple(best.pairs) if modes else (), **extra)
    ver = checker.verify_policy(product, policy)
    returned = checker.policy_reward(product, policy, spec)
    checker.require_within_pmax(ver, mp, "the learned policy")
    out = {
        "model": {"states": model.n_states, "choices": model.n_choices},
        "automaton": {"states": automaton.n_states, "pairs": automaton.n_pairs},
        "product": product.summary(),
        "pmax": float(mp.pmax),
        "pair": best_i,
        "learned": {
            "certified_probability": final_p,
            "probability_one": final_one,
            "steps": best.steps,
            "seconds": round(best.seconds, 4),
            "steps_per_second": round(best.steps_per_second, 1),
            "resets_violation": best.resets_violation,
            "resets_periodic": best.resets_periodic,
            "discounted_return": _return_json(returned, method, args),
        },
        "pairs": [{"pair": i, "certified_probability": last(r)[0], "probability_one": last(r)[1]}
                  for i, r in runs],
        "curve": [[c[0], c[1]] if isinstance(c, tuple) else [c.step, c.probability] for c in best.curve],
        "settings": settings,
        "method": method,
    }
    if modes:
        out["learned"]["resets_target"] = best.resets_target
        out["learned"]["jumps"] = best.jumps
        out["commits_to"] = list(best.pairs)
    if ver.probability != final_p or ver.probability_one != final_one:
        from ltlmdp.errors import InconsistencyError

        raise InconsistencyError(f"the learned policy was certified {final_p!r} during learning "
                                 f"and {ver.probability!r} when verified again")
    return {"json": out, "result": best, "product": product, "policy": policy,
            "pmax_result": mp, "verification": ver}


#: the learners' own rewards (``docs/learn.md``)
RETURN_REWARD = {"algorithm1": "rabin-weighted", "q-rabin": "rabin-weighted",
                 "q-limit-reach": "limit-reach", "q-two-discount": "two-discount"}


def _return_json(res, method: str, args: argparse.Namespace) -> dict:
    """``learned.discounted_return``: the exact return of the learned policy for the
    learner's own reward and discount (:func:`synth.qlearning.own_return`)."""
    out = res.to_json()
    del out["kind"]
    out["reward"] = RETURN_REWARD[method]
    out["gamma"] = args.gamma
    if method in ("algorithm1", "q-rabin"):
        out.update(w_good=args.w_good, w_bad=args.w_bad)
    elif method == "q-limit-reach":
        out["zeta"] = args.zeta
    else:
        out["gamma_b"] = args.gamma_b
    return out


def compute(args: argparse.Namespace, console: Console | None = None) -> dict:
    """What ``ltlmdp learn ... --json`` prints (``docs/learn.md``); errors are exceptions."""
    return _outcome(args, console or Console()).value()


def run(args: argparse.Namespace) -> int:
    return finish("learn", args, _outcome(args, Console.terminal()))


def _outcome(args: argparse.Namespace, console: Console) -> Outcome:
    import checker

    check_outputs(args)
    check_learning_args(args)  # before any work (and the seed is known from here on)
    model = load_model_arg(args, console=console)
    automaton = load_automaton_args(model, args.ltl, args.hoa)
    got = learn_and_certify(model, automaton, args,
                            pairs=None if args.pair is None else [args.pair], console=console)
    checker.require_recheck(model, got["product"].automaton, got["policy"],
                            got["verification"].certificate, "the learned policy")
    out = got["json"]
    out["initial_states"] = len(model.initial_states)
    failed = None
    if args.policy_out:
        failed = write_output(lambda: checker.write_policy(
            args.policy_out, got["policy"], product=got["product"], objective="pmax"), "the policy")

    def report() -> str:
        lr = out["learned"]
        note = initial_note(model)
        lines = ([note] if note else []) + [
            f"product: {out['product']['states']} states, automaton {out['automaton']['states']} "
            f"states / {out['automaton']['pairs']} pair(s); Pmax = {out['pmax']:.6g}"]
        if out["automaton"]["pairs"] == 0:
            lines.append("the automaton has no Rabin pair: no run satisfies the formula, nothing "
                         "to learn")
        else:
            which = (f"pair {out['pair']}" if out["pair"] is not None else
                     f"committing to pair(s) {', '.join(map(str, out.get('commits_to', [])))}")
            lines.append(f"learned ({which}): {lr['steps']} steps in {lr['seconds']:.2f} s "
                         f"({lr['steps_per_second']:.0f} steps/s), seed {args.seed}")
        lines.append(f"certified probability {lr['certified_probability']:.6g}"
                     f"{' (probability one)' if lr['probability_one'] else ''}; certificate re-checked")
        ret = lr.get("discounted_return")
        if ret is not None:
            value = "infinite" if ret["infinite"] else f"{ret['value']:.10g}"
            lines.append(f"discounted return of the learned policy ({ret['reward']} reward, "
                         f"gamma {ret['gamma']:g}): {value}")
        if args.policy_out and not failed and args.policy_out != "-":
            lines.append(f"learned policy written to {args.policy_out}")
        return "\n".join(lines) + "\n"

    return Outcome(out, report, report_stream(args), failed)
