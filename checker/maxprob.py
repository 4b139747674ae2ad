"""Maximal satisfaction probability of a Rabin condition on a product MDP.

The baseline of Baier & Katoen (Thm. 10.127): for each (generalized) Rabin pair
``(Fin_i, Inf_i)``, the *accepting MECs* are the maximal end components of the
product restricted to states outside ``Fin_i`` that meet every mask of
``Inf_i``. ``Pmax(φ)`` is the maximal probability of reaching their union.

The maximal reachability probability of that union, its bounds and the policy outside
the accepting MECs come from the reachability engine (:func:`checker.reach.reachability`:
prob0/prob1 by graph, a numeric method chosen by a parameter, certified bounds), the
same that PRISM properties use.

The optimal policy is memoryless and deterministic. In an accepting MEC of a
plain pair it takes, in each state, an MEC-internal choice that minimises the
graph distance (inside the MEC) to the pair's Inf set, so the run stays in the
MEC and visits Inf infinitely often with probability 1. Outside, it takes
value-optimal choices (within :data:`checker.reach.OPTIMAL_TOLERANCE`) and breaks ties by the
distance to the target along optimal choices, so the target is actually reached.

For a *generalized* pair (two or more Inf masks) a deterministic memoryless
policy may not exist (it would have to alternate between Inf sets). The value
is still exact; the policy then aims at the first Inf mask and
``MaxProbResult.policy_optimal`` tells, by verifying the policy, whether it
achieves Pmax. Build the product of ``automaton.degeneralize()`` to get an
optimal memoryless policy (``ltlmdp check`` does so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ltlmdp.errors import InconsistencyError
from ltlmdp.mdp import MDP
from ltlmdp.product import Product

from checker.graph import (MECDecomposition, attractor_distance, can_reach, mec_decomposition,
                           sccs_within)
from checker.reach import ReachResult, _closer_choice, _solve, max_reachability

__all__ = [
    "MaxProbResult",
    "AcceptingECs",
    "accepting_ecs",
    "exists_accepting_path",
    "max_reachability",
    "max_probability",
    "min_probability",
    "expected_steps",
]


@dataclass(frozen=True, eq=False)
class AcceptingECs:
    """The accepting end components of a product.

    Attributes
    ----------
    states : bool mask over product states in some accepting MEC
    pair_of_state : int16 (int32 from 2**15 pairs on), the first pair whose accepting MEC
        holds the state, -1 otherwise
    decompositions : the MEC decomposition of ``~Fin_i`` for each pair
    accepting_mecs : for each pair, the ids (in its decomposition) of its accepting MECs
    """

    states: np.ndarray
    pair_of_state: np.ndarray
    decompositions: tuple[MECDecomposition, ...]
    accepting_mecs: tuple[np.ndarray, ...]


def accepting_ecs(product: Product) -> AcceptingECs:
    """The accepting MECs of every (generalized) Rabin pair of *product*."""
    mdp = product.mdp
    n = mdp.n_states
    states = np.zeros(n, dtype=bool)
    # (pair ids: a few bytes per state)
    pair_of = np.full(n, -1, dtype=np.int16 if len(product.pairs) < 2 ** 15 else np.int32)
    decs = []
    accs = []
    for i, pair in enumerate(product.pairs):
        dec = mec_decomposition(mdp, ~pair.fin)
        ok = np.ones(dec.n_mecs, dtype=bool)
        inside = dec.mec_of_state >= 0
        for m in pair.inf:
            hit = np.zeros(dec.n_mecs, dtype=bool)
            hit[dec.mec_of_state[inside & m]] = True
            ok &= hit
        acc_ids = np.flatnonzero(ok)
        mask = inside.copy()
        mask[inside] = ok[dec.mec_of_state[inside]]
        pair_of[mask & (pair_of < 0)] = i
        states |= mask
        decs.append(dec)
        accs.append(acc_ids)
    return AcceptingECs(states, pair_of, tuple(decs), tuple(accs))


def exists_accepting_path(product: Product) -> np.ndarray:
    """The product states from which *some* path satisfies the Rabin condition (a graph
    question: every positive-probability transition of every choice is an edge).

    Such a path ends in a cycle avoiding ``Fin_i`` that meets every ``Inf_i`` mask: a
    non-trivial strongly connected component of the states outside ``Fin_i`` (two or
    more states, or one with a self-loop) that meets every mask, reached from the state.
    This is the existential counterpart of :func:`accepting_ecs`: ``E [ phi ]`` of a PRISM
    property, and ``A [ phi ]`` as ``!E [ !phi ]``.
    """
    mdp = product.mdp
    n = mdp.n_states
    src = mdp.transition_state
    looped = np.zeros(n, dtype=bool)
    looped[src[mdp.succ == src]] = True
    cycles = np.zeros(n, dtype=bool)
    for pair in product.pairs:
        inside = ~pair.fin
        n_comp, comp = sccs_within(mdp, inside)      # a label per state of `inside`
        size = np.bincount(comp, minlength=n_comp)
        ok = (size >= 2) | (np.bincount(comp, weights=looped[inside], minlength=n_comp) > 0)
        for m in pair.inf:
            ok &= np.bincount(comp, weights=m[inside], minlength=n_comp) > 0
        mask = np.zeros(n, dtype=bool)
        mask[inside] = ok[comp]
        cycles |= mask
    return can_reach(mdp, cycles)


@dataclass(frozen=True, eq=False)
class MaxProbResult:
    """The maximal probability of the product's Rabin condition, with an optimal policy.

    Attributes
    ----------
    pmax : float
        Pmax at the initial product state (0 and 1 exactly when decided by the graph).
    values : ndarray of float
        Pmax at every product state.
    lower, upper : float
        Sound bounds on Pmax at the initial state.
    accepting : ndarray of bool
        States of accepting end components.
    policy : ndarray of int64 or None
        A product policy (global choice row per product state), memoryless and
        deterministic; None when computed with ``policy=False``.
    expected_steps : float
        Expected number of steps until the policy enters an accepting end component,
        conditioned on entering one; ``inf`` when Pmax is 0, ``0`` when the initial
        state is in an accepting end component, NaN without the policy.
    probability_one, probability_zero : bool
        Pmax = 1 / Pmax = 0 at the initial state, decided by graph analysis.
    prob0, prob1 : ndarray of bool
        Graph-decided masks of Pmax = 0 and Pmax = 1.
    pair_of_state : ndarray of int16 (int32 from 2**15 pairs on)
        The pair whose accepting MEC holds each state (-1 outside).
    policy_optimal : bool
        Whether the policy achieves Pmax (always, except possibly with generalized pairs).
    iterations : int
        Policy-iteration steps.
    method : str
        The reachability engine's method (:class:`checker.reach.ReachResult`:
        ``"policy"``, ``"topological"``, ``"interval"``, or ``"exact"`` when the exact
        solve gave the answer).
    exact : str
        What became of the exact solve (``ReachResult.exact``: ``""`` not needed,
        ``"solved"``, ``"too large: ..."``).
    """

    pmax: float
    values: np.ndarray
    lower: float
    upper: float
    accepting: np.ndarray
    policy: np.ndarray | None
    expected_steps: float
    probability_one: bool
    probability_zero: bool
    prob0: np.ndarray
    prob1: np.ndarray
    pair_of_state: np.ndarray
    policy_optimal: bool
    iterations: int
    method: str = ""
    exact: str = ""


def _ec_policy(product: Product, acc: AcceptingECs) -> np.ndarray:
    """Choices inside accepting MECs: stay in the MEC, move towards its Inf set (first mask)."""
    mdp = product.mdp
    cs = mdp.choice_state
    out = np.full(mdp.n_states, -1, dtype=np.int64)
    for i, (pair, dec, ids) in enumerate(zip(product.pairs, acc.decompositions, acc.accepting_mecs)):
        mine = acc.pair_of_state == i
        if not mine.any():
            continue
        in_acc = np.zeros(mdp.n_states, dtype=bool)
        inside = dec.mec_of_state >= 0
        ok = np.zeros(dec.n_mecs, dtype=bool)
        ok[ids] = True
        in_acc[inside] = ok[dec.mec_of_state[inside]]
        internal = dec.choices & in_acc[cs]
        goal = (pair.inf[0] if pair.inf else np.ones(mdp.n_states, dtype=bool)) & in_acc
        dist = attractor_distance(mdp, goal, choices=internal, restrict=in_acc)
        c = _closer_choice(mdp, dist, internal)
        out[mine] = c[mine]
    return out


def expected_steps(mdp: MDP, policy: np.ndarray, target: np.ndarray, state: int | None = None) -> float:
    """Expected steps until the chain of *policy* enters *target*, conditioned on entering it.

    Returns ``inf`` when the target is not reachable under the policy (by graph).
    """
    s0 = mdp.initial if state is None else int(state)
    target = np.asarray(target, dtype=bool)
    if target[s0]:
        return 0.0
    chosen = np.zeros(mdp.n_choices, dtype=bool)
    chosen[policy] = True
    reach = can_reach(mdp, target, choices=chosen)
    if not reach[s0]:
        return math.inf
    trans = reach & ~target
    ts = np.flatnonzero(trans)
    p = mdp.matrix[policy[ts]]
    p_tt = p[:, ts]
    eye = sp.identity(len(ts), format="csc")
    a = (eye - p_tt).tocsc()
    # x: reach probability under the policy on the transient part
    b = p @ target.astype(np.float64)
    x = _solve(a, b)
    y = _solve(a, x)  # y = E[T 1{reach}]:  (I - P) y = P (x extended) = x on transient states
    i0 = int(np.searchsorted(ts, s0))
    return float(y[i0] / x[i0])


def max_probability(product: Product, *, accepting: AcceptingECs | None = None,
                    policy: bool = True, method: str = "auto") -> MaxProbResult:
    """Pmax of the product's Rabin condition, with sound bounds and an optimal policy.

    Parameters
    ----------
    product : Product
    accepting : AcceptingECs, optional
        The result of :func:`accepting_ecs` on *product*, if already computed.
    policy : bool
        Compute the optimal policy and its expected steps (default). With False
        only the values and bounds are computed (the graph searches and linear
        solves that serve the policy alone are skipped): ``policy`` is then None,
        ``expected_steps`` NaN and ``policy_optimal`` False.
    method : str
        The numeric method of the reachability engine (:func:`checker.reach.reachability`:
        ``"auto"``, ``"policy"``, ``"topological"`` or ``"interval"``).

    Examples
    --------
    >>> from ltlmdp import MDPBuilder, RabinAutomaton, build_product
    >>> b = MDPBuilder(); s0, s1, s2 = b.add_states(3); b.declare_label("a")
    >>> b.label(s1, "a")
    >>> b.add_choice(s0, "go", {s1: 1/3, s2: 2/3}); b.add_choice(s1, "x", {s1: 1.0})
    >>> b.add_choice(s2, "x", {s2: 1.0})
    >>> gf_a = RabinAutomaton.from_table(["a"], [[0, 1], [0, 1]], 0, [([False, False], [[False, True]])])
    >>> r = max_probability(build_product(b.build(), gf_a))
    >>> round(r.pmax, 12), r.lower <= 1/3 <= r.upper
    (0.333333333333, True)
    """
    mdp = product.mdp
    acc = accepting_ecs(product) if accepting is None else accepting
    reach = max_reachability(mdp, acc.states, policy=policy, method=method)
    s0 = mdp.initial
    _check_bounds(reach, s0)
    if not policy:
        return MaxProbResult(
            pmax=float(reach.values[s0]), values=reach.values, lower=float(reach.lower[s0]),
            upper=float(reach.upper[s0]), accepting=acc.states, policy=None,
            expected_steps=math.nan, probability_one=bool(reach.prob1[s0]),
            probability_zero=bool(reach.prob0[s0]), prob0=reach.prob0, prob1=reach.prob1,
            pair_of_state=acc.pair_of_state, policy_optimal=False, iterations=reach.iterations,
            method=reach.method, exact=reach.exact)
    policy = reach.policy.copy()
    ec = _ec_policy(product, acc)
    sel = acc.states & (ec >= 0)
    policy[sel] = ec[sel]
    policy.setflags(write=False)
    generalized = any(len(p.inf) > 1 for p in product.pairs)
    policy_optimal = True
    if generalized and acc.states.any():
        from checker.verify import verify_policy

        ver = verify_policy(product, policy)
        policy_optimal = (ver.probability_one == bool(reach.prob1[s0])
                          and ver.probability_zero == bool(reach.prob0[s0])
                          and abs(ver.probability - reach.values[s0]) <= 1e-9)
    steps = expected_steps(mdp, policy, acc.states) if not reach.prob0[s0] else math.inf
    return MaxProbResult(
        pmax=float(reach.values[s0]),
        values=reach.values,
        lower=float(reach.lower[s0]),
        upper=float(reach.upper[s0]),
        accepting=acc.states,
        policy=policy,
        expected_steps=steps,
        probability_one=bool(reach.prob1[s0]),
        probability_zero=bool(reach.prob0[s0]),
        prob0=reach.prob0,
        prob1=reach.prob1,
        pair_of_state=acc.pair_of_state,
        policy_optimal=policy_optimal,
        iterations=reach.iterations,
        method=reach.method,
        exact=reach.exact,
    )


def _check_bounds(reach: ReachResult, s0: int) -> None:
    """InconsistencyError if the bounds cross or contradict the graph's answer at *s0*."""
    lo, v, hi = float(reach.lower[s0]), float(reach.values[s0]), float(reach.upper[s0])
    if not (0.0 <= lo <= v <= hi <= 1.0):
        raise InconsistencyError(f"the bounds of Pmax cross: lower {lo!r}, value {v!r}, "
                                 f"upper {hi!r} (expected 0 <= lower <= value <= upper <= 1)")
    if reach.prob1[s0] and not lo == v == hi == 1.0:
        raise InconsistencyError(f"Pmax is 1 by graph but the numbers say [{lo!r}, {hi!r}]")
    if reach.prob0[s0] and not lo == v == hi == 0.0:
        raise InconsistencyError(f"Pmax is 0 by graph but the numbers say [{lo!r}, {hi!r}]")


def min_probability(product_of_negation: Product) -> tuple[float, float, float]:
    """Pmin(φ) = 1 - Pmax(¬φ), from the product with an automaton for ¬φ.

    Returns ``(pmin, lower, upper)``.
    """
    r = max_probability(product_of_negation)
    return 1.0 - r.pmax, 1.0 - r.upper, 1.0 - r.lower
