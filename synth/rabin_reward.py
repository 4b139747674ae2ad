"""The paper's synthesis: Rabin-weighted discounted reward per pair, certified by the checker.

Sadigh et al. (CDC 2014), Section IV-A: for every Rabin pair ``(G_i, B_i)`` of the
product, reward ``w_G > 0`` in ``G_i``, ``w_B < 0`` in ``B_i`` and 0 elsewhere
(:func:`rabin_rewards`; a state in both sets gets ``w_B``), maximise the expected
discounted utility (:func:`synth.discounted.solve_discounted`), and keep a
pair's optimal policy if it satisfies the formula. Theorem 1 says that when a
probability-one policy exists, some pair, ``gamma`` close enough to 1 and ``w_B``
negative enough make every optimal policy a probability-one one; it gives no
values, so :func:`synthesize` searches a schedule of ``(gamma, w_B)``.

What this module guarantees and what it does not:

- Every policy is *certified* by :func:`checker.verify_policy` (induced chain,
  bottom SCCs, exact probability, probability-one flag by graph analysis). The
  pair is chosen by certified probability, never by utility.
- The result always carries the scheme's own certified probability, the true
  maximum ``Pmax`` (:func:`checker.max_probability`), the gap, and the checker's
  optimal policy *beside* it (``checker_policy``); the checker's policy is never
  reported as the scheme's.
- The discounted Rabin reward does not reach ``Pmax`` on every MDP, not even as
  ``gamma -> 1`` (Hahn et al., "Omega-Regular Objectives in Model-Free
  Reinforcement Learning", TACAS 2019): as ``gamma -> 1`` the utility ranks
  policies by their expected long-run frequency of ``G`` visits, which prefers a
  risky policy with frequent ``G`` visits to a sure one with rare visits
  (see ``tests/test_synth_rabin.py`` for small examples with their numbers).
  A search that ends without reaching ``Pmax`` reports ``reached = False``.

Generalized Rabin pairs (several Inf masks) have no single ``G`` set: the
automaton is degeneralized first (:meth:`RabinAutomaton.degeneralize`) and the
product rebuilt; ``SynthesisResult.product`` is then that product, and the
policy refers to its states.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

import checker
from ltlmdp.errors import AutomatonError, InconsistencyError, ParameterError, SolverError
from ltlmdp.product import Product, build_product
from synth.discounted import (LP_AGREEMENT, MAX_SCALE, DiscountedResult, check_discount,
                              require_lp_agreement, solve_discounted)

__all__ = [
    "rabin_rewards",
    "default_schedule",
    "synthesize_pair",
    "synthesize",
    "synthesize_first_reaching",
    "PairResult",
    "SearchStep",
    "SynthesisResult",
    "REACHED_TOLERANCE",
    "DEFAULT_GAMMAS",
]

logger = logging.getLogger(__name__)

#: certified probability and Pmax are taken as equal within this (when Pmax is not 1 by graph)
REACHED_TOLERANCE = 1e-9
#: the discount factors of the default search schedule
DEFAULT_GAMMAS: tuple[float, ...] = (0.9, 0.99, 0.999, 0.9999)
#: PI's first solve starts from the greedy policy of at most this many VI sweeps (see
#: synth.discounted.WARM_START_REL). 0: PI's own look-ahead improvement
#: (synth.discounted.PI_LOOKAHEAD_SWEEPS) makes a warm start redundant (it was slower
#: with one on the large grid worlds: docs/benchmarks.md, "Design measurements"). Later steps
#: of the search start from the pair's policy of the previous step (fewer evaluations,
#: same optimum)
WARM_START_SWEEPS = 0
#: the default schedule tries w_B = -w_G * 10^k for k in range(DEFAULT_W_BAD_STEPS)
DEFAULT_W_BAD_STEPS = 4


def rabin_rewards(product: Product, pair: int, w_good: float = 500.0,
                  w_bad: float = -500.0) -> np.ndarray:
    """The paper's reward ``W^i`` over product states for Rabin pair *pair*.

    ``w_good`` on ``G_i``, ``w_bad`` on ``B_i`` (also on states in both), 0
    elsewhere. A pair without an Inf mask has ``G_i`` = all states.

    Raises
    ------
    AutomatonError
        For a pair index out of range, or a generalized pair (degeneralize the
        automaton first; :func:`synthesize` does).
    ParameterError
        Unless ``w_good > 0 > w_bad`` (the paper's signs).
    """
    pairs = product.pairs
    if not 0 <= int(pair) < len(pairs):
        raise AutomatonError(
            f"pair {pair} does not exist (the automaton has {len(pairs)} pair(s): 0..{len(pairs) - 1})")
    if not (float(w_good) > 0.0 > float(w_bad)):
        raise ParameterError(f"rewards need w_good > 0 > w_bad, got w_good={w_good}, w_bad={w_bad}")
    p = pairs[int(pair)]
    if len(p.inf) > 1:
        raise AutomatonError(
            f"pair {pair} is a generalized Rabin pair ({len(p.inf)} Inf sets) and has no single G "
            "set; degeneralize the automaton first")
    out = np.where(p.good, float(w_good), 0.0)
    out[p.bad] = float(w_bad)
    return out


def default_schedule(w_good: float = 500.0) -> tuple[tuple[float, float], ...]:
    """``(gamma, w_B)`` steps: gamma in :data:`DEFAULT_GAMMAS`, w_B = -w_G, -10 w_G, ...

    Ordered by gamma, then by w_B from -w_G downwards: the cheap (small gamma,
    mild w_B) problems come first, and every combination of the grid is tried
    before the search gives up.
    """
    return tuple((g, -float(w_good) * 10.0 ** k)
                 for g in DEFAULT_GAMMAS for k in range(DEFAULT_W_BAD_STEPS))


@dataclass(frozen=True, eq=False)
class PairResult:
    """One pair's optimal policy at one ``(gamma, w_B)``, with its certificate.

    Attributes
    ----------
    index : int
        The Rabin pair.
    gamma, w_good, w_bad : float
    value_initial : float
        Optimal discounted utility at the initial product state.
    certified_probability : float
        Satisfaction probability of the policy, by :func:`checker.verify_policy`.
    probability_one : bool
        Probability one, decided by graph analysis.
    policy : ndarray of int64
        The product policy.
    solve : DiscountedResult
    verification : checker.Verification
    """

    index: int
    gamma: float
    w_good: float
    w_bad: float
    value_initial: float
    certified_probability: float
    probability_one: bool
    policy: np.ndarray
    solve: DiscountedResult
    verification: Any

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "gamma": self.gamma,
            "w_good": self.w_good,
            "w_bad": self.w_bad,
            "value_initial": self.value_initial,
            "certified_probability": self.certified_probability,
            "probability_one": self.probability_one,
            "solver": self.solve.summary(),
        }


@dataclass(frozen=True, eq=False)
class SearchStep:
    """One ``(gamma, w_B)`` tried: every pair's result and the best certified one."""

    gamma: float
    w_bad: float
    pairs: tuple[PairResult, ...]
    best_pair: int
    certified_probability: float
    probability_one: bool
    reached: bool
    #: pairs whose solve returned no answer at this step, with the solver's message
    failures: tuple[tuple[int, str], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "gamma": self.gamma,
            "w_bad": self.w_bad,
            "best_pair": self.best_pair,
            "certified_probability": self.certified_probability,
            "probability_one": self.probability_one,
            "reached": self.reached,
            "pairs": [p.to_dict() for p in self.pairs],
            "failures": [{"index": i, "error": msg} for i, msg in self.failures],
        }


@dataclass(frozen=True, eq=False)
class SynthesisResult:
    """The outcome of :func:`synthesize`.

    Attributes
    ----------
    product : Product
        The product the policy lives on (degeneralized if the input's pairs were generalized).
    pair : int or None
        The chosen pair (highest certified probability; ties: earliest step, lowest index);
        None when the automaton has no pair.
    policy : ndarray of int64
        The scheme's product policy (of the chosen pair at the chosen step).
    certified_probability, probability_one, probability_zero :
        Its certified satisfaction probability and graph-decided flags.
    certificate : checker.Certificate
    pmax : float
        Maximal satisfaction probability (:func:`checker.max_probability`).
    pmax_probability_one : bool
        Pmax = 1, decided by graph analysis.
    gap : float
        ``pmax - certified_probability`` (within 1e-9 of 0 when ``reached``).
    reached : bool
        Whether the scheme's policy attains Pmax (probability-one flags when Pmax
        is 1 by graph, else ``|diff| <= 1e-9``).
    gamma, w_good, w_bad : float
        The chosen step's parameters.
    method : str
    pairs : tuple of PairResult
        Every pair at the chosen step.
    search : tuple of SearchStep
        Every step tried, in order (the first is the caller's ``(gamma, w_bad)``).
    checker_policy : ndarray of int64
        The checker's optimal policy, offered beside the scheme's.
    checker_probability : float
        Its probability (Pmax); not the scheme's.
    degeneralized : bool
    seconds : float
    """

    product: Product
    pair: int | None
    policy: np.ndarray
    certified_probability: float
    probability_one: bool
    probability_zero: bool
    certificate: Any
    pmax: float
    pmax_probability_one: bool
    gap: float
    reached: bool
    gamma: float
    w_good: float
    w_bad: float
    method: str
    pairs: tuple[PairResult, ...]
    search: tuple[SearchStep, ...]
    checker_policy: np.ndarray
    checker_probability: float
    degeneralized: bool
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON contract of ``ltlmdp synth --json`` (without the policies)."""
        return {
            "method": self.method,
            "pair": self.pair,
            "gamma": self.gamma,
            "w_good": self.w_good,
            "w_bad": self.w_bad,
            "certified_probability": self.certified_probability,
            "probability_one": self.probability_one,
            "probability_zero": self.probability_zero,
            "pmax": self.pmax,
            "pmax_probability_one": self.pmax_probability_one,
            "gap": self.gap,
            "reached": self.reached,
            "checker_probability": self.checker_probability,
            "degeneralized": self.degeneralized,
            "product_states": int(self.product.n_states),
            "seconds": self.seconds,
            "pairs": [p.to_dict() for p in self.pairs],
            "search": [s.to_dict() for s in self.search],
        }


def synthesize_pair(product: Product, pair: int, *, method: Literal["lp", "pi", "vi"] = "pi",
                    gamma: float = 0.98, w_good: float = 500.0, w_bad: float = -500.0,
                    **solve_options: Any) -> PairResult:
    """Solve pair *pair*'s discounted problem and certify its optimal policy.

    Raises
    ------
    SolverError
        If the solver does not return an answer (status not optimal/converged).
    """
    w = rabin_rewards(product, pair, w_good, w_bad)
    res = solve_discounted(product.mdp, w, gamma, method=method, **solve_options)
    if not res.ok:
        raise SolverError(
            f"the {method} solve of pair {pair} (gamma={gamma}, w_bad={w_bad}) returned status "
            f"{res.status!r}; no policy to certify")
    scale = max(1.0, float(np.max(np.abs(w), initial=0.0)) / (1.0 - float(gamma)))
    require_lp_agreement(res, scale, f"pair {pair} (gamma={gamma}, w_bad={w_bad})")
    ver = checker.verify_policy(product, res.policy)
    return PairResult(
        index=int(pair), gamma=float(gamma), w_good=float(w_good), w_bad=float(w_bad),
        value_initial=float(res.values[product.initial]),
        certified_probability=float(ver.probability),
        probability_one=bool(ver.probability_one), policy=res.policy, solve=res,
        verification=ver,
    )


def _matches(prob: float, one: bool, pmax: float, pmax_one: bool) -> bool:
    if pmax_one:
        return one
    return abs(prob - pmax) <= REACHED_TOLERANCE


def _rank(p: PairResult) -> tuple[bool, float]:
    return (p.probability_one, p.certified_probability)


def _check_parameters(steps: Iterable[tuple[float, float]], w_good: float) -> None:
    """ParameterError unless every step has 0 < gamma < 1 and w_good > 0 > w_bad, all finite."""
    if not (np.isfinite(float(w_good)) and float(w_good) > 0.0):
        raise ParameterError(f"w_good must be a finite number > 0, got {w_good!r}")
    for g, wb in steps:
        check_discount(g)
        if not (np.isfinite(wb) and wb < 0.0):
            raise ParameterError(f"w_bad must be a finite number < 0, got {wb!r} "
                                 f"(rewards need w_good > 0 > w_bad)")
        scale = max(float(w_good), -wb) / (1.0 - g)
        if not scale <= MAX_SCALE:
            raise ParameterError(
                f"w_good={w_good:g} and w_bad={wb:g} with gamma={g:g} give utilities up to "
                f"{scale:g} (expected max(w_good, -w_bad) / (1 - gamma) <= {MAX_SCALE:g})")


def synthesize(
    product: Product,
    *,
    method: Literal["lp", "pi", "vi"] = "pi",
    gamma: float = 0.98,
    w_good: float = 500.0,
    w_bad: float = -500.0,
    search: bool = True,
    schedule: Iterable[tuple[float, float]] | None = None,
    progress: Callable[[int, int, float, float], None] | None = None,
    **solve_options: Any,
) -> SynthesisResult:
    """The paper's synthesis with certification and the Theorem 1 search.

    Parameters
    ----------
    product : Product
        Built with :func:`ltlmdp.product.build_product`.
    method : {"pi", "lp", "vi"}
        Discounted solver (see :func:`synth.discounted.solve_discounted`).
    gamma, w_good, w_bad : float
        The first step (the paper's gridworld: 0.98, 500, -500).
    search : bool
        If the first step does not attain Pmax, try *schedule* in order and stop
        at the first step that does.
    schedule : iterable of (gamma, w_bad), optional
        Default :func:`default_schedule` of *w_good* (16 steps); a step equal to
        the first one is not repeated.
    progress : callable, optional
        ``progress(k, total, gamma, w_bad)`` before step ``k`` (from 1) of at most
        *total* (the search stops at the first step that attains Pmax).
    **solve_options :
        Passed to :func:`solve_discounted` (``solver``, ``tol``, ``evaluation``, ...).
        With ``method="pi"`` later steps start from the pair's previous policy
        (and the first solve from :data:`WARM_START_SWEEPS` VI sweeps, if set).
        Value iteration needs about ``20 / (1 - gamma)`` sweeps per solve, i.e.
        ~200k at gamma = 0.9999: prefer ``"pi"`` for the search.

    Returns
    -------
    SynthesisResult
        The best certified policy over all steps tried (the step that reached
        Pmax, else the highest certified probability; ties go to the earliest
        step and lowest pair). A solve that returns no answer (e.g. value
        iteration hitting its iteration limit) is recorded in its step's
        ``failures`` and the search goes on.

        When the automaton has no Rabin pair (an unsatisfiable formula), no run
        is accepted: Pmax = 0, nothing is solved, ``pair`` is None, ``search`` is
        empty and the policy is the checker's (every policy has probability 0).

    Raises
    ------
    SolverError
        If no solve of any step returned an answer.
    ParameterError
        For gamma outside (0, 1), w_good <= 0, w_bad >= 0, or a value that is not finite.
    InconsistencyError
        If a certified policy contradicts Pmax (above it, or probability one where
        Pmax is not), the checker's own optimal policy does not attain Pmax, or the
        LP and policy iteration disagree beyond :data:`LP_AGREEMENT`.
    """
    t0 = time.perf_counter()
    degeneralized = False
    if product.automaton.is_generalized and any(len(p.inf) > 1 for p in product.pairs):
        product = build_product(product.model, product.automaton.degeneralize())
        degeneralized = True
    mp = checker.max_probability(product)
    pmax, pmax_one = float(mp.pmax), bool(mp.probability_one)
    chk = checker.verify_policy(product, mp.policy)
    chk_prob = float(chk.probability)
    checker.require_within_pmax(chk, mp, "the checker's optimal policy")
    if not _matches(chk_prob, bool(chk.probability_one), pmax, pmax_one):
        raise InconsistencyError(f"the checker's optimal policy is certified with probability "
                                 f"{chk_prob:.12g}, not Pmax {pmax:.12g}")

    if len(product.pairs) == 0:  # no run is accepted: Pmax = 0, every policy is optimal
        _check_parameters([(float(gamma), float(w_bad))], w_good)
        return SynthesisResult(
            product=product, pair=None, policy=np.asarray(mp.policy, dtype=np.int64),
            certified_probability=chk_prob, probability_one=bool(chk.probability_one),
            probability_zero=bool(chk.probability_zero), certificate=chk.certificate, pmax=pmax,
            pmax_probability_one=pmax_one, gap=pmax - chk_prob, reached=True, gamma=float(gamma),
            w_good=float(w_good), w_bad=float(w_bad), method=method, pairs=(), search=(),
            checker_policy=np.asarray(mp.policy, dtype=np.int64), checker_probability=chk_prob,
            degeneralized=degeneralized, seconds=time.perf_counter() - t0)

    steps_in: list[tuple[float, float]] = [(float(gamma), float(w_bad))]
    if search:
        sched = default_schedule(w_good) if schedule is None else tuple(schedule)
        for g, wb in sched:
            step = (float(g), float(wb))
            if step not in steps_in:
                steps_in.append(step)

    _check_parameters(steps_in, w_good)  # bad parameters are the caller's error, not a failed step

    steps: list[SearchStep] = []
    best: tuple[int, PairResult] | None = None
    warm = method == "pi" and "initial_policy" not in solve_options
    if warm:
        solve_options.setdefault("warm_start_sweeps", WARM_START_SWEEPS)
    previous: dict[int, np.ndarray] = {}
    for k, (g, wb) in enumerate(steps_in, start=1):
        if progress is not None:
            progress(k, len(steps_in), g, wb)
        results = []
        failures = []
        for i in range(len(product.pairs)):
            opts = dict(solve_options)
            if warm and i in previous:  # PI from the pair's policy of the previous step
                opts["initial_policy"] = previous[i]
                opts.pop("warm_start_sweeps", None)
            try:
                pr = synthesize_pair(product, i, method=method, gamma=g, w_good=w_good, w_bad=wb,
                                     **opts)
            except SolverError as exc:  # recorded; the search goes on with the next step
                logger.info("gamma=%g w_bad=%g pair %d: %s", g, wb, i, exc)
                failures.append((i, str(exc)))
                continue
            previous[i] = pr.policy
            results.append(pr)
        results = tuple(results)
        if not results:
            steps.append(SearchStep(g, wb, (), -1, float("nan"), False, False, tuple(failures)))
            continue
        top = max(results, key=_rank)  # max keeps the first (lowest index) of equals
        reached = _matches(top.certified_probability, top.probability_one, pmax, pmax_one)
        steps.append(SearchStep(g, wb, results, top.index, top.certified_probability,
                                top.probability_one, reached, tuple(failures)))
        logger.info("gamma=%g w_bad=%g: pair %d certified %.12g (Pmax %.12g)%s", g, wb,
                    top.index, top.certified_probability, pmax, " reached" if reached else "")
        if best is None or _rank(top) > _rank(best[1]):
            best = (len(steps) - 1, top)
        if reached:
            best = (len(steps) - 1, top)
            break
    if best is None:
        first = steps[0].failures[0][1] if steps and steps[0].failures else "no step was tried"
        raise SolverError(f"no solve of the search returned an answer ({len(steps)} steps); first: {first}")
    k, chosen = best
    ver = chosen.verification
    reached = steps[k].reached
    gap = pmax - chosen.certified_probability
    for st in steps:  # no certified policy may beat Pmax
        for pr in st.pairs:
            checker.require_within_pmax(pr.verification, mp, f"the scheme's policy of pair "
                                        f"{pr.index} (gamma={st.gamma:g}, w_B={st.w_bad:g})")
    return SynthesisResult(
        product=product, pair=chosen.index, policy=chosen.policy,
        certified_probability=chosen.certified_probability,
        probability_one=chosen.probability_one, probability_zero=bool(ver.probability_zero),
        certificate=ver.certificate, pmax=pmax, pmax_probability_one=pmax_one,
        gap=float(gap), reached=bool(reached), gamma=chosen.gamma, w_good=float(w_good),
        w_bad=chosen.w_bad, method=method, pairs=steps[k].pairs, search=tuple(steps),
        checker_policy=np.asarray(mp.policy, dtype=np.int64), checker_probability=chk_prob,
        degeneralized=degeneralized, seconds=time.perf_counter() - t0,
    )



def synthesize_first_reaching(
    products: Iterable[tuple[str, Callable[[], Product]]], **options: Any
) -> tuple[str, SynthesisResult, list[tuple[str, SynthesisResult]]]:
    """:func:`synthesize` on the products of equivalent automata, in turn, until one reaches Pmax.

    The scheme's success depends on the automaton's Rabin pairs, not only on its
    language (a parity chain or a round-robin counter changes what the per-pair
    reward sees). *products* yields ``(name, build)`` pairs; ``build()`` makes the
    product, only when its turn comes. *options* go to :func:`synthesize`.

    Returns
    -------
    (name, result, tried)
        The first result that reaches Pmax, else the one with the highest certified
        probability (the earliest on ties), its name, and every ``(name, result)``
        tried in order.
    """
    tried: list[tuple[str, SynthesisResult]] = []
    best: tuple[str, SynthesisResult] | None = None
    for name, build in products:
        r = synthesize(build(), **options)
        tried.append((name, r))
        if best is None or r.reached or (
                r.certified_probability > best[1].certified_probability + REACHED_TOLERANCE):
            best = (name, r)
        if r.reached:
            break
    if best is None:
        raise ValueError("no automaton to synthesize with")
    return best[0], best[1], tried
