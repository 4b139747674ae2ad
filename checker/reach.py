"""Reachability probabilities: the one engine, for the maximum and the minimum, on MDPs
and Markov chains.

:func:`reachability` gives, at every state, the maximal (or minimal) probability of
reaching a set T, with sound bounds, as PRISM's ``MDPModelChecker.computeReachProbs``
and Storm's ``SparseMdpPrctlHelper`` do:

1. **Graph precomputation, once** (:func:`checker.graph.prob01`): the states of
   probability exactly 0 and exactly 1 (prob0a / prob1e for the maximum, prob0e /
   prob1a for the minimum, one search for a Markov chain). No float is compared with
   0 or 1: these values are exact, and the bounds of every other ("maybe") state
   stay inside [0, 1) and (0, 1], whatever the rounding.
2. **A numeric method on the maybe states**, the *method* parameter:

   ``"policy"``
       Policy iteration on all maybe states at once. For the maximum it starts from a
       proper policy (each state takes a choice that moves closer, in the graph, to
       the probability-1 states; where the greedy choice after :data:`WARM_SWEEPS`
       steps of value iteration leaves the maybe states, that one instead:
       :func:`_warm_policy`) and switches a choice only on a strict improvement
       (more than :data:`IMPROVEMENT_THRESHOLD`), so every policy it visits is proper
       and every evaluation a nonsingular sparse linear system; for the minimum every
       policy is proper (the maybe states of the minimum hold no end component: a
       scheduler staying in one would avoid T surely, so its states would be in
       prob0e). Evaluations are sparse LU or BiCGSTAB by structure
       (:mod:`ltlmdp.linalg`); at most :data:`MAX_PI_ITERATIONS` steps.
   ``"topological"``
       The maybe states split into strongly connected components, solved in
       topological order of the component graph, a whole layer of ready components at
       a time (Kahn's algorithm, vectorised), with a value and proven lower and upper
       bounds per state. A component of one state has the closed form
       ``opt_c (P_c x_out) / P_c(out)`` (``P_c(out)`` the probability of leaving it;
       monotone, so it maps the bounds of the states it leads to onto its own, rounded
       outwards). Larger components of a layer are solved together: value iteration
       from below, each step rounded down (so every iterate is a lower bound), until it
       stops moving (:data:`STALL`, relative); then an upper bound by the certificate of
       step 3 for the greedy policy at the lower iterate (one sparse solve: the
       "optimistic" guess of optimistic value iteration, but shaped to fall where it
       must); else interval iteration (an upper iterate from 1, each step rounded up,
       until both are within :data:`GAP`). When that has not converged within
       :data:`II_ITERATIONS` steps (slowly mixing components, or end components, which
       keep the upper iterate up), the component's values and policy come from
       ``"policy"`` on its sub-model (each transition out of it going to a two-branch
       gadget with the value already known), and its bounds from step 3 on the
       component, with the bounds of the states outside as constants.
   ``"interval"``
       The component solver of ``"topological"`` on all maybe states as one group.
   ``"auto"`` (default)
       ``"policy"`` for the maximum on an MDP when the optimal *policy* is asked for
       (its last policy, tie-broken, is proper and optimal by construction), else
       ``"topological"``, except that the maximum and the minimum go to ``"policy"``
       on all maybe states at once when components of :data:`BIG_COMPONENT` states or
       more hold most of them (:func:`_few_large`): the layers then buy nothing,
       interval iteration rarely converges on such components, and value iteration
       from below may take thousands of steps to stop moving.

3. **Proven bounds** (:func:`_certify`; ``"policy"``, and the components of
   ``"topological"``). The model is taken as read: each choice's float64
   probabilities are the rationals they are, divided by their exact sum (the readers
   accept sums within 1e-9 of 1; as a distribution, the choice is what the graph
   analysis of step 1 assumes). For the final values ``v`` and policy σ the bounds
   are ``v - δ e`` and ``v + δ e`` (clipped to [0, 1]), where ``e`` solves
   ``(I - P_σ) e = ρ``, ρ being twice each row's residual and rounding margin: the
   residual accumulated until the maybe states are left, so that each state's bound
   is as wide as its own neighbourhood needs (a uniform δ cannot pass a strict check
   at a state with no direct exit, and an absolute slack ε in the check bounds the
   values only up to ε times the expected time to leave, which can be 2^100 steps).
   δ is estimated from the residual, then verified by fixpoint checks:

   - for the maximum, ``v - δ e`` a sub-fixpoint of σ's operator (so below what σ
     achieves; ``e`` also proves σ proper: ``P_σ e < e`` exactly, impossible on a
     closed set without exit) and ``v + δ e`` a pre-fixpoint of the Bellman operator
     (so above its least fixpoint, the maximum, by Knaster-Tarski);
   - for the minimum, ``v - δ e`` a sub-fixpoint of the Bellman operator (below its
     unique fixpoint: every policy leaves the maybe states of the minimum) and
     ``v + δ e`` a pre-fixpoint of σ's.

   Each check allows for its own rounding, one-sidedly and rigorously
   (:func:`_margins`: a row of k terms computed as ``y`` is exactly within
   ``4 (k + 2) u y + 4 (k + 2) 2^-1022`` of ``y``, u = 2^-53, the constants ``b``
   counted among the terms, subnormals and flush-to-zero covered; the division by the
   row's sum adds its distance from 1): ``up(T_c(x)) <= x_i`` for an upper bound,
   ``down(T_c(x)) >= x_i`` for a lower one, never an absolute slack. The Bellman side
   checks every row, so rows tied in value with σ's but slower (symmetric choices)
   need ``e`` to fall along them too: ``e`` is then raised to the longest accumulated
   need over all rows (:func:`_raised`: value iteration, then rounds of policy
   iteration, :data:`W_ROUNDS`), and for the maximum, when the maybe states hold end
   components, checked on their quotient (each end component one state, its internal
   choices left out, as interval iteration does: Haddad & Monmege 2014, Baier et al.
   2017), after which every policy leaves. A side that nothing proves takes the
   trivial bound (0 or 1): the bounds widen, they never exclude the value.

4. **The exact fallback** (:mod:`checker.exact`, *exact*): when the bounds at an
   initial state are wider than :data:`EXACT_RTOL` of its value (:data:`EXACT_ATOL`
   where it is about 0) and the maybe system is within the exact solve's limits, the
   maybe states are solved in rational arithmetic from the same model as read (a
   Markov chain by one exact elimination, an MDP by exact policy iteration from the
   float policy, made proper first for the maximum); the values are then the floats
   nearest the exact ones and the bounds the floats just around them
   (``ReachResult.method`` ``"exact"``); when the system is too large,
   ``ReachResult.exact`` says so and the float bounds stay.

Every question about the probability of reaching a set comes here: ``ltlmdp check
--ltl`` (:func:`checker.maxprob.max_probability`, on the accepting end components of
the product), PRISM properties (:mod:`checker.props`: ``P`` operators of until and
reachability, and LTL path formulas through the product), with the same method choice.

The two numeric cores work on a system ``x = opt_c (b_c + P_c x)`` over the maybe
states (:class:`_System`: the constant vector ``b`` per choice, the choice matrix
``P`` among maybe states, the rows of each state): :func:`_iterate` (policy
iteration) and :func:`_certify` (the bounds; the bound range, the unit of the δ it
reports, each row's count of float terms and its probability sum are parameters). An
expected-reward objective is the same system with the rewards in ``b`` and the bound
range ``[0, inf)`` after its own graph precomputation (the states that reach T with
probability below 1 have an infinite expected reward); its exact fallback is
:func:`checker.exact.solve_exact` / :func:`checker.exact.policy_iteration_exact`.

No Python loop runs over states: the loops are over policy-iteration steps, component
layers and iteration steps.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from ltlmdp import linalg
from ltlmdp.errors import InconsistencyError, SolverError
from ltlmdp.mdp import MDP, index_dtype
from ltlmdp.util import concat_ranges

from checker._segments import SegmentReduce
from checker.graph import (attractor_distance, can_reach, choices_inside, component_layers,
                           group_argmin, prob0e, prob01, sccs_within)

__all__ = [
    "ReachResult",
    "reachability",
    "max_reachability",
    "METHODS",
    "OPTIMAL_TOLERANCE",
    "IMPROVEMENT_THRESHOLD",
    "MAX_PI_ITERATIONS",
    "CERTIFY_TRIES",
    "GAP",
    "II_ITERATIONS",
    "EXACT_RTOL",
    "EXACT_ATOL",
]

log = logging.getLogger(__name__)

#: the values of *method*
METHODS = ("auto", "policy", "topological", "interval")
#: the unit roundoff of float64 (round to nearest)
_UNIT = 2.0 ** -53
#: the absolute allowance per term for underflow: the smallest normal float (so that
#: arithmetic flushing subnormals to zero is covered too)
_TINY = 2.0 ** -1022
#: verifications of a certificate's δ (estimated from the residual, then 1.5 times larger
#: each time it fails) before that side of the bounds is given up
CERTIFY_TRIES = 5
#: rounds of policy iteration that raise the direction of a side checked on every row
#: (:func:`_raised`), at most
W_ROUNDS = 4
#: value-iteration steps of :func:`_raised` before each check
W_SWEEPS = 20
#: the largest δ a side checked on every row may take along its direction (built so that
#: the policy's rows need about 1/2): rows needing more make the direction fall along
#: them (:func:`_bellman`)
DELTA_CAP = 4.0
#: relative residual of an iterative solve of the expected time to leave (a direction for
#: the certificate, not a value)
LEAVE_TIME_RTOL = 1e-6
#: a choice counts as value-optimal if its value is within this of the state's value
OPTIMAL_TOLERANCE = 1e-11
#: policy iteration switches a choice only if it improves by more than this
IMPROVEMENT_THRESHOLD = 1e-13
#: policy iteration stops after this many steps (its last policy is then certified as
#: any other)
MAX_PI_ITERATIONS = 10_000
#: interval iteration on a component stops when upper and lower are this close everywhere
GAP = 1e-12
#: steps of interval iteration on a component before policy iteration takes over
II_ITERATIONS = 1000
#: components of at least this many states get five times the steps (their policy
#: iteration is the costlier)
BIG_COMPONENT = 10_000
#: ... and when such components hold this share of the maybe states, the maximum is
#: solved on all of them at once (:func:`_few_large`)
WHOLE_SHARE = 0.5
#: a Markov chain whose maybe states are at most this many, in components of at most
#: :data:`CHAIN_TINY` states, is solved at once too (one sparse LU of a nearly triangular
#: system and its certificate), not layer by layer: the layers' fixed cost dominates there
#: (deep chains such as brp's: :func:`_tiny_chain`)
CHAIN_WHOLE = 100_000
CHAIN_TINY = 64
#: the lower iterate has stopped when no value moves by more than this in a step (relative
#: to the group's largest value)
STALL = 1e-15
#: the exact solve is tried when the bounds at an initial state are wider than this
#: share of its value ...
EXACT_RTOL = 1e-9
#: ... or than this where the value is about 0
EXACT_ATOL = 1e-12
#: rows per block of a certificate's checks (:func:`_weighted`)
_ROW_BLOCK = 1 << 18
#: transitions per block of :func:`_maybe_system`
_BLOCK = 1 << 18


@dataclass(frozen=True, eq=False)
class ReachResult:
    """Optimal reachability probabilities.

    Attributes
    ----------
    values : float per state (exactly 0 on ``prob0``, exactly 1 on ``prob1``)
    lower, upper : proven bounds per state on the model as read (module docstring, step
        3); off prob0 and prob1 the lower bound is below 1 and the upper above 0
    prob0, prob1 : the graph-decided masks of probability 0 and 1
    policy : one choice per state (global choice row): an optimal one on the maybe
        states; with ``policy=True`` also the choices the values do not need (see
        :func:`reachability`), else the first choice on the decided states
    iterations : policy-iteration steps (of all maybe states, or of the components that
        needed it)
    delta : the largest distance from a value to its bounds
    method : the numeric method used (``"policy"``, ``"topological"`` or ``"interval"``;
        ``"auto"`` says which it chose), or ``"exact"`` when the exact solve gave the
        values and bounds
    sweeps : value- and interval-iteration steps of the components, summed
    exact : ``""`` when the float bounds were tight enough, ``"solved"`` when the exact
        solve was made, else why it was not (``"too large: ..."``, ``"failed: ..."``)
    """

    values: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    prob0: np.ndarray
    prob1: np.ndarray
    policy: np.ndarray
    iterations: int
    delta: float
    method: str = "policy"
    sweeps: int = 0
    exact: str = ""


def reachability(mdp: MDP, target: np.ndarray, *, minimize: bool = False,
                 method: str = "auto", policy: bool = False, exact: bool = True
                 ) -> ReachResult:
    """The maximal (or, with *minimize*, minimal) probability of reaching *target* at
    every state, with sound bounds (see the module docstring).

    Parameters
    ----------
    mdp : MDP (a Markov chain -- one choice per state -- has one answer for both)
    target : bool mask over states
    minimize : the minimum over schedulers instead of the maximum
    method : ``"auto"``, ``"policy"``, ``"topological"`` or ``"interval"``
    policy : bool
        Also choose the optimal policy's choices that the values do not need. For the
        maximum: on the probability-1 states a choice that stays among them and moves
        closer to the target, and on the maybe states, among the value-optimal choices
        (within :data:`OPTIMAL_TOLERANCE`), one closest to the probability-1 states
        along value-optimal choices, so that the target is actually reached (with
        ``"policy"`` the values are then those of that policy, if it loses no value).
        For the minimum: on the probability-0 states a choice that stays among them.
        Without it the policy is an optimal choice on the maybe states and the first
        choice elsewhere; the values and bounds do not depend on it, except that
        ``"auto"`` picks ``"policy"`` for the maximum with it.
    exact : bool
        Solve the maybe states exactly (:mod:`checker.exact`) when the bounds at the
        initial states are wider than :data:`EXACT_RTOL` of their values
        (:data:`EXACT_ATOL` about 0) and the system is within the exact solve's limits
        (default; ``ReachResult.exact`` says what happened).

    Returns
    -------
    ReachResult
        The policy is only meaningful outside *target* (callers choose the policy
        inside the target).

    Examples
    --------
    >>> from ltlmdp.mdp import MDPBuilder
    >>> b = MDPBuilder(); _ = b.add_states(4)
    >>> b.add_choice(0, "a", {1: 0.5, 2: 0.5}); b.add_choice(0, "b", {3: 1.0})
    >>> b.add_choice(1, "x", {1: 1.0}); b.add_choice(2, "x", {0: 0.5, 3: 0.5})
    >>> b.add_choice(3, "x", {3: 1.0})
    >>> m = b.build(); goal = np.array([False, True, False, False])
    >>> r = reachability(m, goal)
    >>> round(float(r.values[0]), 12), bool(r.lower[0] <= 2 / 3 <= r.upper[0])
    (0.666666666667, True)
    >>> [round(float(reachability(m, goal, method=x).values[0]), 12) for x in METHODS]
    [0.666666666667, 0.666666666667, 0.666666666667, 0.666666666667]
    >>> float(reachability(m, goal, minimize=True).values[0])
    0.0
    """
    if method not in METHODS:
        raise ValueError(f"unknown reachability method {method!r} (expected one of "
                         f"{', '.join(METHODS)})")
    target = np.asarray(target, dtype=bool)
    dtmc = mdp.n_choices == mdp.n_states
    minimize = minimize and not dtmc
    p0, p1 = prob01(mdp, target, minimize=minimize)
    maybe = ~p0 & ~p1
    if method == "auto" and policy and not minimize and not dtmc:
        method = "policy"
    comps = None
    if method in ("auto", "topological") and maybe.any():
        comps = sccs_within(mdp, maybe)
        size = np.bincount(comps[1], minlength=comps[0])
        k = int(np.count_nonzero(maybe))
        if method == "auto" and (_few_large(size, k) or dtmc and _tiny_chain(size, k)):
            method, comps = "whole", None
    if method in ("whole", "policy"):
        try:
            if method == "whole":
                values, lower, upper, choice, iterations = _whole(mdp, p0, p1, minimize)
            else:
                values, lower, upper, choice, iterations = _policy_method(
                    mdp, target, p0, p1, minimize=minimize, want_policy=policy)
            used, sweeps = "policy", 0
        except SolverError as exc:   # a policy's matrix singular in floating point
            log.info("policy iteration failed (%s); the maybe states by \"interval\"", exc)
            method = "interval"
    if method not in ("whole", "policy"):
        # columns: value, lower bound, upper bound
        X = np.repeat(np.where(p1, 1.0, 0.0)[:, None], 3, axis=1)
        choice = mdp.row_starts[:-1].astype(np.int64)  # (a copy)
        sweeps, iterations, used = 0, 0, ("topological" if method == "auto" else method)
        if maybe.any():
            sweeps, iterations, used = _solve_maybe(mdp, maybe, X, choice, minimize, comps)
        values, lower, upper = (np.ascontiguousarray(X[:, i]) for i in range(3))
        del X
        if policy and not dtmc:
            _decided_policy(mdp, target, p0, p1, choice, minimize)
            if not minimize and maybe.any():
                ms = np.flatnonzero(maybe)
                mch = np.flatnonzero(maybe[mdp.choice_state])
                q = (mdp.matrix @ values)[mch]
                optimal = q >= values[mdp.choice_state[mch]] - OPTIMAL_TOLERANCE
                choice[ms] = _toward(mdp, p1, ms, mch, optimal, choice[ms])
    note = ""
    if exact and maybe.any():
        asked = np.asarray(mdp.initial_states)
        asked = asked[maybe[asked]]
        if _too_wide(values[asked], lower[asked], upper[asked]):
            got = _exact_maybe(mdp, maybe, p1, choice, minimize=minimize, dtmc=dtmc)
            if isinstance(got, str):
                note = got
                log.info("the bounds are wide and the exact solve was not made: %s", got)
            else:
                values, lower, upper, choice = got
                used, note = "exact", "solved"
    lower = np.minimum(lower, values)
    upper = np.maximum(upper, values)
    # not decided by the graph: never surely 0 or 1 (rounding may have reached them)
    lower[maybe] = np.minimum(lower[maybe], np.nextafter(1.0, 0.0))
    upper[maybe] = np.maximum(upper[maybe], np.nextafter(0.0, 1.0))
    delta = float(max((values - lower).max(), (upper - values).max())) if maybe.any() else 0.0
    choice = choice.astype(np.int64, copy=False)
    for a in (values, lower, upper, choice, p0, p1):
        a.setflags(write=False)
    return ReachResult(values, lower, upper, p0, p1, choice, iterations, delta, used, sweeps,
                       note)


def _too_wide(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether bounds are wider than :data:`EXACT_RTOL` of the value (or
    :data:`EXACT_ATOL` where the value is about 0) at some state."""
    return bool(np.any(hi - lo > np.maximum(EXACT_RTOL * np.abs(v), EXACT_ATOL)))


def _exact_maybe(mdp: MDP, maybe: np.ndarray, p1: np.ndarray, choice: np.ndarray, *,
                 minimize: bool, dtmc: bool
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | str:
    """The maybe states solved exactly (:mod:`checker.exact`): ``(values, lower, upper,
    policy)`` over all states, the bounds the floats just around the exact values; or
    why it was not made (a limit of :data:`checker.exact.DEFAULT_LIMITS`).

    A Markov chain is one exact solve; an MDP exact policy iteration from the float
    policy *choice* (for the maximum made proper first: the states it keeps among the
    maybe states forever take the choice closest to the probability-1 states)."""
    import checker.exact as ex

    limits = ex.DEFAULT_LIMITS
    ms = np.flatnonzero(maybe)
    k = len(ms)
    if k > limits.unknowns:
        return f"too large: {k:,} unknowns, more than the exact solve's {limits.unknowns:,}"
    cs = mdp.choice_state
    m_idx = np.full(mdp.n_states, -1, dtype=np.int64)
    m_idx[ms] = np.arange(k)
    mch = np.flatnonzero(maybe[cs])
    lens = (mdp.indptr[mch + 1] - mdp.indptr[mch]).astype(np.int64)
    if int(lens.sum()) + k > limits.fill:
        return (f"too large: {int(lens.sum()):,} transitions, more than the exact solve's "
                f"{limits.fill:,} entries")
    dist = None
    if not minimize and not dtmc:
        in_maybe = np.zeros(mdp.n_choices, dtype=bool)
        in_maybe[mch] = True
        dist = attractor_distance(mdp, p1, choices=in_maybe, restrict=maybe | p1)
    _b, P, near = _maybe_system(mdp, maybe, p1, mch, m_idx, dist)
    # the constants exactly: each choice's probabilities of moving into p1, summed exactly
    tr = concat_ranges(mdp.indptr[mch], lens)
    into = p1[mdp.succ[tr]]
    counts = np.bincount(np.repeat(np.arange(len(mch)), lens), weights=into,
                         minlength=len(mch)).astype(np.int64)
    ptr = np.concatenate([[0], np.cumsum(counts)])
    b = ex.row_sums_exact(ptr, mdp.prob[tr][into])
    # each row normalised by its exact probability sum
    diag = ex.row_sums_exact(np.concatenate([[0], np.cumsum(lens)]), mdp.prob[tr])
    grp = m_idx[cs[mch]]
    starts = np.searchsorted(grp, np.arange(k))
    try:
        if dtmc:
            x = ex.solve_exact(P, b, limits=limits, diag=diag)
            cur = np.arange(k)
        else:
            cur = np.searchsorted(mch, choice[ms])
            if not minimize:
                cur = _made_proper(P, lens, cur, near, grp, k)
            x, cur, _it = ex.policy_iteration_exact(P, b, starts, cur, minimize=minimize,
                                                    limits=limits, diag=diag)
    except ex.ExactLimitError as exc:
        return f"too large: {exc}"
    except SolverError as exc:
        return f"failed: {exc}"
    v, lo, hi = ex.float_bounds(x)
    values = np.where(p1, 1.0, 0.0)
    lower, upper = values.copy(), values.copy()
    values[ms], lower[ms], upper[ms] = v, lo, hi
    policy = np.asarray(choice, dtype=np.int64).copy()
    policy[ms] = mch[cur]
    return values, lower, upper, policy


def _made_proper(P: sp.csr_array, lens: np.ndarray, cur: np.ndarray, near: np.ndarray,
                 grp: np.ndarray, k: int) -> np.ndarray:
    """The policy *cur* (a row per maybe state) with the states that it keeps among the
    maybe states forever switched to the row closest to probability 1 (*near*): then
    every state leaves (those kept reach the others or probability 1 along strictly
    closer rows)."""
    from scipy.sparse import csgraph

    pc = P[cur]
    exits = lens[cur] > np.diff(pc.indptr)   # a transition out of the maybe states
    # the states that reach an exit under cur: search the reversed graph from a source
    # joined to the exits
    src = np.repeat(np.arange(k), np.diff(pc.indptr))
    rows = np.concatenate([pc.indices, np.full(int(exits.sum()), k)])
    cols = np.concatenate([src, np.flatnonzero(exits)])
    rev = sp.csr_array((np.ones(len(rows)), (rows, cols)), shape=(k + 1, k + 1))
    seen = np.zeros(k + 1, dtype=bool)
    seen[csgraph.breadth_first_order(rev, k, directed=True, return_predecessors=False)] = True
    stuck = ~seen[:k]
    if not stuck.any():
        return cur
    toward = group_argmin(near, grp, k, near < np.iinfo(np.int32).max)
    return np.where(stuck, toward, cur)


def max_reachability(mdp: MDP, target: np.ndarray, *, policy: bool = True,
                     method: str = "auto") -> ReachResult:
    """:func:`reachability` of the maximum, with the optimal policy by default (the
    policy is only meaningful outside *target*)."""
    return reachability(mdp, target, policy=policy, method=method)


# ------------------------------------------------------------------ policies
def _closer_choice(mdp: MDP, dist: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """Per state, the allowed choice whose nearest successor has the smallest distance (-1: none)."""
    far = np.iinfo(np.int32).max  # unreachable (distances are below the number of states)
    d32 = np.where(dist >= 0, dist, far).astype(np.int32)
    best = np.minimum.reduceat(d32[mdp.succ], mdp.indptr[:-1]) if len(mdp.succ) else np.zeros(
        0, dtype=np.int32)
    return group_argmin(best, mdp.choice_state, mdp.n_states, allowed & (best < far))


def _decided_policy(mdp: MDP, target: np.ndarray, p0: np.ndarray, p1: np.ndarray,
                    policy: np.ndarray, minimize: bool) -> None:
    """The choices of the graph-decided states that matter, into *policy*: for the maximum
    on the probability-1 states (not in the target) one that stays among them and moves
    closer to the target; for the minimum on the probability-0 states one that stays
    among them (prob0e guarantees one)."""
    cs = mdp.choice_state
    if minimize:
        inside = choices_inside(mdp, p0)
        first = group_argmin(np.zeros(mdp.n_choices, dtype=np.int32), cs, mdp.n_states, inside)
        sel = p0 & (first >= 0)
        policy[sel] = first[sel]
        return
    in1 = choices_inside(mdp, p1)
    d1 = attractor_distance(mdp, target, choices=in1, restrict=p1)
    c1 = _closer_choice(mdp, d1, in1 & ~target[cs])
    sel = p1 & ~target & (c1 >= 0)
    policy[sel] = c1[sel]


def _toward(mdp: MDP, p1: np.ndarray, ms: np.ndarray, mch: np.ndarray, optimal: np.ndarray,
            fallback: np.ndarray) -> np.ndarray:
    """Per maybe state of *ms*: among its value-optimal choices (*optimal*, a mask over its
    choices *mch*), one closest to *p1* along value-optimal choices; *fallback* where none
    reaches it."""
    opt_mask = np.zeros(mdp.n_choices, dtype=bool)
    opt_mask[mch[optimal]] = True
    d_opt = attractor_distance(mdp, p1, choices=opt_mask)
    c_opt = _closer_choice(mdp, d_opt, opt_mask)[ms]
    return np.where(c_opt >= 0, c_opt, fallback)


# ------------------------------------------------------- the numeric cores
class _System(NamedTuple):
    """``x = opt_c (b[c] + P[c] x)`` over k states: ``b`` the constant part of each choice
    row, ``P`` (rows: choices, columns: states) the rest, ``grp[c]`` the state of row c
    and ``starts[i]`` the first row of state i (rows grouped by state)."""

    b: np.ndarray
    P: sp.csr_array
    grp: np.ndarray
    starts: np.ndarray


def _group_best(q: np.ndarray, starts: np.ndarray, grp: np.ndarray, minimize: bool = False
                ) -> tuple[np.ndarray, np.ndarray]:
    """Per group (contiguous: group g begins at ``starts[g]``, ``grp[i]`` is the group of
    element i): the largest (smallest) *q* and the index of its first such element.
    Two segment reductions, no sort."""
    best = (np.minimum if minimize else np.maximum).reduceat(q, starts)
    at_best = np.flatnonzero(q == best[grp])
    return best, at_best[np.searchsorted(at_best, starts)]


def _groups(lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(starts, grp)`` of consecutive groups of the (positive) *lengths*."""
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    return starts, np.repeat(np.arange(len(lengths)), lengths)


def _solve(a: sp.csc_array, b: np.ndarray, method: str = "auto",
           x0: np.ndarray | None = None, rtol: float = linalg.RESIDUAL_TOL,
           factors: dict | None = None) -> np.ndarray:
    """Policy evaluation: LU or BiCGSTAB by structure (:mod:`ltlmdp.linalg`); with
    *factors*, its LU kept there under ``"lu"`` (None after an iterative answer)."""
    try:
        x, _used = linalg.solve(a, b, method=method, x0=x0, rtol=rtol, factors=factors)
    except RuntimeError as exc:  # singular: a policy that is not proper
        raise SolverError(f"policy evaluation failed: {exc}") from None
    return x


def _evaluate(system: _System, cur: np.ndarray, lin: str, fmt: str, x0: np.ndarray | None,
              rtol: float = linalg.RESIDUAL_TOL, factors: dict | None = None
              ) -> tuple[np.ndarray, sp.sparray]:
    """The values of the policy *cur* (a row per state), and its matrix ``I - P_cur``;
    with *factors* (a dict), the LU of that matrix kept in it under ``"lu"`` and the
    policy under ``"policy"`` (anything it held before is dropped first)."""
    k = len(system.starts)
    if factors is not None:
        factors.clear()   # (the last LU is not alive during this factorization)
    a = (sp.identity(k, format=fmt) - system.P[cur]).asformat(fmt)
    x = _solve(a, system.b[cur], lin, x0, rtol, factors)
    if factors is not None:
        factors["policy"] = cur
    return x, a


def _iterate(system: _System, cur: np.ndarray, *, minimize: bool, lin: str, fmt: str,
             relative: bool = False, factors: dict | None = None, warm: int = 0
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Policy iteration from the proper policy *cur* (a row per state): evaluate, switch
    each state to its best row where that improves by more than
    :data:`IMPROVEMENT_THRESHOLD` (with *relative*, times ``max(1, |value|)``: values
    that are not probabilities, as expected rewards), until nothing does or
    :data:`MAX_PI_ITERATIONS`. With *warm*, the first policy is :func:`_warm_policy`'s
    after that many value-iteration steps (still proper).

    Returns the last policy, its values, the row values ``q = b + P v`` and the steps;
    with *factors* (a dict), the LU of the last evaluation is left in it
    (:func:`_evaluate`), for the certificate's solve with the same matrix.
    """
    v = np.zeros(len(system.starts))
    if warm:
        cur = _warm_policy(system, cur, minimize, warm)
    iterations = 0
    while True:
        iterations += 1
        v, a = _evaluate(system, cur, lin, fmt, v, factors=factors)
        del a   # (not alive during the next factorization)
        q = system.b + system.P @ v
        best, first = _group_best(q, system.starts, system.grp, minimize)
        slack = (IMPROVEMENT_THRESHOLD * np.maximum(1.0, np.abs(q[cur])) if relative
                 else IMPROVEMENT_THRESHOLD)
        improve = best < q[cur] - slack if minimize else best > q[cur] + slack
        if not improve.any() or iterations >= MAX_PI_ITERATIONS:
            return cur, v, q, iterations
        cur = np.where(improve, first, cur)
        del q, best, first, improve


#: value-iteration steps before policy iteration on a whole system (:func:`_warm_policy`)
WARM_SWEEPS = 50


def _warm_policy(system: _System, proper: np.ndarray, minimize: bool, sweeps: int
                 ) -> np.ndarray:
    """A proper first policy for policy iteration, better than *proper* (a proper policy:
    a row per state): the greedy rows after *sweeps* value-iteration steps from 0 where
    the run leaves the system from there under them, *proper*'s rows elsewhere.

    Proper: a state of the first kind leaves with positive probability along greedy rows
    (it is chosen so); one of the second moves, with positive probability, to a state
    that leaves along *proper*'s rows, closer in the graph (*proper* is proper), or of
    the first kind. So from every state the system is left with positive probability,
    hence surely. Value iteration from 0 gives lower values, so a greedy row may stay in
    a cycle (the minimum of a cost whose loop looks cheaper for a few steps): those
    states keep *proper*'s rows, whatever the value.
    """
    from scipy.sparse.csgraph import breadth_first_order

    k = len(system.starts)
    P, starts, grp = system.P, system.starts, system.grp
    if k == 0 or sweeps <= 0:
        return proper
    best = SegmentReduce(np.diff(np.append(starts, P.shape[0])), minimize=minimize)
    x = np.zeros(k)
    for _ in range(sweeps):
        x = best(system.b + P @ x)
    greedy = _group_best(system.b + P @ x, starts, grp, minimize)[1]
    # the states that leave along greedy rows: backward search from the rows that leave
    rows = P[greedy]
    leaves = rows.sum(axis=1) < 1.0 - 1e-12
    src = np.repeat(np.arange(k), np.diff(rows.indptr))
    pos = rows.data > 0.0
    # the reversed graph of the greedy rows, and a node k before the states that leave
    tail = np.concatenate([rows.indices[pos], np.full(int(leaves.sum()), k)])
    head = np.concatenate([src[pos], np.flatnonzero(leaves)])
    g = sp.csr_array((np.ones(len(tail), dtype=np.int8), (tail, head)), shape=(k + 1, k + 1))
    good = np.zeros(k + 1, dtype=bool)
    good[breadth_first_order(g, k, directed=True, return_predecessors=False)] = True
    return np.where(good[:k], greedy, proper)


def _certify(system: _System, v: np.ndarray, cur: np.ndarray, *, minimize: bool,
             bounds: tuple[float, float] = (0.0, 1.0), scale: float = 1.0,
             terms: np.ndarray | None = None, lu=None, lin: str = "auto",
             quotient=None, constants: tuple[np.ndarray, np.ndarray] | None = None,
             sums: np.ndarray | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """``(δ, lower, upper)``: bounds around the values *v* of the policy *cur* (a row per
    state) that the fixpoint checks of the module docstring prove, and δ, the largest
    distance from *v* to them in units of *scale* (``inf`` when a side could not be
    certified and takes the whole range *bounds*).

    Every check allows for its own rounding (:func:`_margins`): *terms* is, per row,
    how many floating-point products and sums made ``b[c] + P[c] x`` (default: the
    row's entries of ``P`` plus one; a caller whose ``b`` is itself a sum of several
    floats counts them). The bounds are ``v -+ δ e`` (:func:`_weighted`) with ``e`` the
    expected residual accumulated until leaving the states, ``(I - P_cur) e = ρ`` for
    the policy's rows' residuals and rounding margins ``ρ`` (doubled), so ``δ`` is
    about 1 and each state's bound as tight as its own neighbourhood allows (*lu*, when
    given, solves with ``I - P_cur``: a solver, or a dict holding one under ``"lu"``,
    emptied once the policy's side is done so that the LU is not alive during the
    Bellman side's solves; else the solve is by *lin*).

    For the maximum the lower bound is a sub-fixpoint of *cur*'s operator (below what
    *cur* achieves: ``e`` also proves *cur* proper, :func:`_proper`) and the upper bound
    a pre-fixpoint of the Bellman operator (above its least fixpoint, :func:`_bellman`);
    *quotient*, when given, is called when that check fails: it returns ``(mec,
    internal)``, each state's maximal end component (-1: none) and the rows that stay
    inside theirs, and the upper bound is then checked on the quotient of the end
    components (constant on each, their internal rows left out). For the minimum the
    lower bound is a sub-fixpoint of the Bellman operator (sound because every policy
    of the system leaves it with probability 1: for reachability, true of the maybe
    states of the minimum) and the upper bound a pre-fixpoint of *cur*'s.

    With *constants* ``(b_lower, b_upper)`` the lower side is checked with the constants
    ``b_lower`` and the upper side with ``b_upper`` instead of ``system.b`` (a group of
    states whose transitions out lead to states with bounds, not values). With *sums*
    (each row's probabilities summed in floating point) the checks hold for the rows
    divided by their exact sums (:func:`_margins`).
    """
    P = system.P
    floor, ceiling = bounds
    k = len(v)
    if k == 0:
        return 0.0, np.zeros(0), np.zeros(0)
    v = np.clip(v, floor, ceiling)
    terms = (np.diff(P.indptr) + 1) if terms is None else np.asarray(terms)
    rel, tiny = _margins(terms, sums)
    b_lo, b_hi = (system.b, system.b) if constants is None else constants
    pc = P[cur]
    ar = np.arange(k)
    own_lo = (b_lo[cur], pc, ar, rel[cur], tiny[cur])
    own_hi = (b_hi[cur], pc, ar, rel[cur], tiny[cur])
    rho = _residual(*own_lo, v)
    if constants is not None:
        rho = np.maximum(rho, _residual(*own_hi, v))
    holder = lu if isinstance(lu, dict) else None
    solver = holder.get("lu") if holder is not None else lu
    e = _direction(pc, rho, solver, lin)
    del rho
    sys_lo, sys_hi = system._replace(b=b_lo), system._replace(b=b_hi)
    side = _policy_side(own_hi if minimize else own_lo, v, e, solver, lin, upper=minimize,
                        bounds=bounds)
    del own_lo, own_hi, pc
    solver = None
    if holder is not None:   # (the LU is not alive during the Bellman side's solves)
        holder.clear()
    if minimize:
        hi = side
        lo = _bellman(sys_lo, rel, tiny, v, e, cur, upper=False, bounds=bounds, lin=lin)
    else:
        lo = side
        hi = _bellman(sys_hi, rel, tiny, v, e, cur, upper=True, bounds=bounds,
                      quotient=quotient, lin=lin)
    failed = lo is None or hi is None
    lo = np.full(k, floor) if lo is None else np.minimum(lo, v)
    hi = np.full(k, ceiling) if hi is None else np.maximum(hi, v)
    if failed:
        return math.inf, lo, hi
    return float(max(np.max(v - lo), np.max(hi - v))) / scale, lo, hi


def _margins(terms: np.ndarray, sums: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the relative and absolute margins ``(rel, tiny)`` that bound the rounding
    of a row's value computed in floating point from *terms* nonnegative products and
    sums (in any order): the exact value lies within ``y rel + tiny`` of the computed
    ``y`` (:func:`_round_up`, :func:`_round_down`).

    A sum of k products of nonnegative floats has a relative error below
    ``γ_k = k u / (1 - k u)`` (u = 2^-53) plus an absolute ``k 2^-1075`` for underflow;
    ``rel = 4 (k + 2) u`` covers ``γ_k`` and the rounding of applying the margin itself,
    and ``tiny = 4 (k + 2) 2^-1022`` the underflow, also where subnormal results are
    flushed to zero.

    With *sums* (each row's probabilities summed in floating point) the margins also
    cover dividing the row by its exact probability sum: the model's rows are read as
    distributions (:mod:`checker.reach`'s docstring), and a row's float probabilities
    may sum to 1 only within rounding (or within the readers' tolerance of 1e-9);
    ``rel`` grows by that sum's distance from 1 and its own rounding.
    """
    k = 4.0 * (np.asarray(terms, dtype=np.float64) + 2.0)
    rel = k * _UNIT
    if sums is not None:
        rel = 2.0 * rel + np.abs(np.asarray(sums, dtype=np.float64) - 1.0) * (1.0 + 1e-6) \
            + 4.0 * _UNIT
    return rel, k * _TINY


def _round_up(y: np.ndarray, rel: np.ndarray, tiny: np.ndarray) -> np.ndarray:
    """An upper bound on the exact value of rows computed as *y* (:func:`_margins`)."""
    return y + (y * rel + tiny)


def _round_down(y: np.ndarray, rel: np.ndarray, tiny: np.ndarray) -> np.ndarray:
    """A lower bound on the exact value of rows computed as *y* (:func:`_margins`), at
    least 0 (the rows are sums of nonnegative terms)."""
    return np.maximum(y - (y * rel + tiny), 0.0)


def _residual(b, P, grp, rel, tiny, v) -> np.ndarray:
    """Per row, twice what separates its value from its state's and its rounding margin:
    the amount the certificate's direction must fall by along the row."""
    q = b + P @ v
    return 2.0 * (np.abs(q - v[grp]) + (q * rel + tiny))


def _holds(b, P, grp, rel, tiny, x, *, upper: bool, bounds: tuple[float, float]) -> np.ndarray:
    """Per row c: whether the exact ``b[c] + P[c] x`` is provably at most (*upper*) or at
    least ``x[grp[c]]``; a state at the top (bottom) of *bounds* needs no check."""
    y = P @ x
    y += b
    xi = x[grp]
    m = y * rel
    m += tiny
    if upper:    # (_round_up, in place)
        y += m
        ok = y <= xi
        ok |= xi >= bounds[1]
    else:        # (_round_down)
        y -= m
        ok = y >= xi
        ok |= xi <= bounds[0]
    return ok


def _direction(pc, rho: np.ndarray, lu=None, lin: str = "auto") -> np.ndarray | None:
    """``(I - pc)^{-1} rho`` for the policy matrix *pc* (*lu* solves with ``I - pc`` when
    given), made nonnegative; None when it cannot be had (a singular matrix: a policy
    that does not leave). Only a direction for the certificates: its accuracy is not
    relied on (the checks are)."""
    k = pc.shape[0]
    try:
        if lu is not None:
            e = lu.solve(rho)
        else:
            fmt = "csr" if lin == "iterative" else "csc"
            a = (sp.identity(k, format=fmt) - pc).asformat(fmt)
            e, _used = linalg.solve(a, rho, method=lin, rtol=LEAVE_TIME_RTOL)
    except (RuntimeError, ValueError):
        return None
    if not np.all(np.isfinite(e)):
        return None
    return np.maximum(e, 0.0)


def _proper(pc, rel: np.ndarray, tiny: np.ndarray, e: np.ndarray) -> bool:
    """Whether *e* proves the policy matrix *pc* proper (every state leaves the states
    with probability 1): exactly ``pc e < e`` at every state, which a closed set
    without exit cannot satisfy (its stationary distribution π has ``π pc e = π e``)."""
    return bool(np.all(_round_up(pc @ e, rel, tiny) < e))


def _policy_side(own, v, e, lu, lin, *, upper: bool, bounds: tuple[float, float]
                 ) -> np.ndarray | None:
    """The side of the bounds checked on the policy's rows *own* (``(b, P, grp, rel,
    tiny)`` of them): along the direction *e*, else along the expected time to leave
    (``(I - P) w = 1``); for the lower side the direction must also prove the policy
    proper (the sub-fixpoint is then below its values)."""
    for direction in (e, None):
        if direction is None:
            direction = _direction(own[1], np.ones(len(v)), lu, lin)
        if direction is None:
            continue
        if not upper and not _proper(own[1], own[3], own[4], direction):
            continue
        x = _weighted(*own, v, direction, upper=upper, bounds=bounds)[0]
        if x is not None:
            return x
    return None


def _weighted(b, P, grp, rel, tiny, v, w, *, upper: bool, bounds: tuple[float, float],
              active: np.ndarray | None = None, cap: float = math.inf
              ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(x, None)``: the tightest ``x = v + δ w`` (*upper*; ``v - δ w`` else), clipped to
    *bounds*, found to pass :func:`_holds` on the rows (those of the mask *active*,
    when given); or ``(None, failing)`` with a mask of the rows that failed: those that
    no δ up to *cap* satisfies. δ is estimated from the residual (solving each row's
    condition for it), then verified, and grown when the check fails. The rows go in
    blocks of :data:`_ROW_BLOCK` (temporaries of a block's size). A state whose value is
    at the top (bottom) of *bounds* keeps it (its rows need no check)."""
    floor, ceiling = bounds
    blocks = _row_blocks(len(b), active)
    at_end = (v >= ceiling) if upper else (v <= floor)
    if at_end.any():
        w = np.where(at_end, 0.0, w)

    def need(sel):
        pb = P[sel]
        tv = pb @ v
        tv += b[sel]
        pw = pb @ w
        g = grp[sel]
        # each row needs c <= δ a: upper, (tv + δ pw)(1 + rel) + tiny <= vi + δ wi;
        # lower, (tv - δ pw)(1 - rel) - tiny >= vi - δ wi (:func:`_need`)
        return _need(tv, pw, v[g], w[g], rel[sel], tiny[sel], upper)

    def within(a, c):   # rows that a δ of at most cap satisfies, a > 0
        return (a > 0.0) & ((c <= cap * a) if cap < math.inf else True)

    delta = 0.0
    for sel in blocks:
        a, c = need(sel)
        pos = within(a, c) & ~at_end[grp[sel]]
        delta = max(delta, float(np.max(c[pos] / a[pos], initial=0.0)))
    # with δ at least that, these states reach the top (bottom) too
    at_end |= ((v + delta * w >= ceiling) if upper else (v - delta * w <= floor))
    failing = np.zeros(len(b), dtype=bool)
    for sel in blocks:
        a, c = need(sel)
        failing[sel] = (c > delta * a) & ~within(a, c) & ~at_end[grp[sel]]
    del a, c
    if failing.any():
        return None, failing
    delta = delta * (1.0 + 2.0 ** -20) + 1e-300
    ok = np.ones(len(b), dtype=bool)
    for _ in range(CERTIFY_TRIES):
        x = np.minimum(v + delta * w, ceiling) if upper else np.maximum(v - delta * w, floor)
        for sel in blocks:
            ok[sel] = _holds(b[sel], P[sel], grp[sel], rel[sel], tiny[sel], x, upper=upper,
                             bounds=bounds)
        if ok.all():
            return x, None
        delta *= 1.5
    return None, ~ok


def _row_blocks(n: int, active: np.ndarray | None) -> list:
    """The rows (all *n*, or those of the mask *active*) in blocks of about
    :data:`_ROW_BLOCK`: slices, or index arrays."""
    if active is None:
        return [slice(lo, min(lo + _ROW_BLOCK, n)) for lo in range(0, max(n, 1), _ROW_BLOCK)]
    idx = np.flatnonzero(active)
    return [idx[lo:lo + _ROW_BLOCK] for lo in range(0, max(len(idx), 1), _ROW_BLOCK)]


def _need(tv, pw, vi, wi, rel, tiny, upper: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(a, c)``: per row, ``v + δ w`` (*upper*; ``v - δ w`` else) passes the row's check
    (:func:`_holds`) when ``c <= δ a``, given the row's value ``tv`` at *v* and ``pw`` at
    *w*, and its state's ``vi`` and ``wi``: an estimate on the safe side of the check's
    own rounding (of ``v -+ δ w``, of the row's sum, of the margin), so that a row it
    passes fails only by a second-order term (δ is then grown)."""
    # (in place: these arrays have a row each)
    f = rel * 2.0
    f += 8.0 * _UNIT          # the rounding of the row beyond its margin
    a = f * pw
    c = f * tv
    del f
    if upper:   # a = (1 - 2u) wi - (1 + f) pw;  c = (1 + f) tv + tiny - (1 - 2u) vi
        a += pw
        np.subtract((1.0 - 2.0 * _UNIT) * wi, a, out=a)
        c += tv
        c -= (1.0 - 2.0 * _UNIT) * vi
    else:       # a = (1 + 2u) wi - (1 - f) pw;  c = (1 + 2u) vi - (1 - f) tv + tiny
        a -= pw
        a += (1.0 + 2.0 * _UNIT) * wi
        c -= tv
        c += (1.0 + 2.0 * _UNIT) * vi
    c += tiny
    return a, c


def _bellman(system: _System, rel: np.ndarray, tiny: np.ndarray, v: np.ndarray,
             e: np.ndarray | None, cur: np.ndarray, *, upper: bool,
             bounds: tuple[float, float], quotient=None, lin: str = "auto"
             ) -> np.ndarray | None:
    """The side of the bounds checked on every row (the Bellman operator's): ``v -+ δ e``
    for *cur*'s direction *e*; when that fails, with *e* raised to the longest
    accumulated need over the rows (rows tied in value with their state's need the
    direction to fall along them too: :func:`_raised`), and then, for the maximum
    (*upper*) when *quotient* gives end components, the same on the quotient of the end
    components. None when nothing passes."""
    b, P, grp = system.b, system.P, system.grp
    k = len(v)
    if e is not None:
        x = _weighted(b, P, grp, rel, tiny, v, e, upper=upper, bounds=bounds, cap=DELTA_CAP)[0]
        if x is not None:
            return x
    col = np.arange(k)        # each state's state in the quotient
    n_q = k
    rows_q = cur              # a row per quotient state
    active = None             # the rows checked (None: all)
    v_ex = v                  # the values, constant on each end component
    e_q = e
    for attempt in range(2):
        if attempt:   # the quotient of the end components
            if not upper or quotient is None:
                return None
            mec, internal = quotient()
            if not np.any(mec >= 0):
                return None
            rep = np.arange(k)
            first = np.full(int(mec.max()) + 1, k)
            np.minimum.at(first, mec[mec >= 0], np.flatnonzero(mec >= 0))
            rep = np.where(mec >= 0, first[np.maximum(mec, 0)], rep)
            kept = np.flatnonzero(rep == np.arange(k))
            n_q = len(kept)
            pos = np.full(k, -1, dtype=np.int64)
            pos[kept] = np.arange(n_q)
            col = pos[rep]
            vq = np.full(n_q, -np.inf)
            np.maximum.at(vq, col, v)
            v_ex = vq[col]
            active = ~np.asarray(internal, dtype=bool)
            # an end component's row: its best row that leaves it
            rows_q = cur[kept].copy()
            leaving = np.flatnonzero(active & (mec[grp] >= 0))
            if np.any(np.bincount(col[grp[leaving]], minlength=n_q)[col[mec >= 0]] == 0):
                return None   # (an end component without a way out: not a maybe state)
            q = b[leaving] + P[leaving] @ v_ex
            best = _first_per_group(leaving, col[grp[leaving]], -q)
            rows_q[col[grp[best]]] = best
            del q, leaving, best
            rho = _residual(b[rows_q], P[rows_q], kept, rel[rows_q], tiny[rows_q], v_ex)
            e_q = _direction(_quotient_rows(P, rows_q, col, n_q), rho, lin=lin)
            if e_q is None:
                return None
            x = _weighted(b, P, grp, rel, tiny, v_ex, e_q[col], upper=upper, bounds=bounds,
                          active=active, cap=DELTA_CAP)[0]
            if x is not None:
                return x
        if e_q is None:
            continue
        x = _raised(b, P, grp, rel, tiny, v_ex, e_q, col, rows_q, active, upper=upper,
                    bounds=bounds, lin=lin)
        if x is not None:
            return x
    return None


def _raised(b, P, grp, rel, tiny, v, e, col, rows_q, active, *, upper: bool,
            bounds: tuple[float, float], lin: str) -> np.ndarray | None:
    """The certificate along the direction *e* (a value per quotient state; *col*: each
    state's) raised to the longest accumulated need over the rows (of the mask
    *active*, when given): ``e = max_c (r_c + P_c e)`` with ``r_c`` twice what row c
    needs (rows tied in value with their state's: the direction must fall along them)
    or, for a row with room to spare, that room (negative: the direction may rise
    along it by that much), finite when no end component is among the rows.

    By :data:`W_SWEEPS` steps of value iteration from *e*, then rounds of policy
    iteration from the rows *rows_q* (one per quotient state), each a solve and as many
    steps again, up to :data:`W_ROUNDS`; the certificate (:func:`_weighted`) is tried
    after each. None when nothing passes."""
    n_q = len(rows_q)
    if active is None and len(col) == n_q:
        # every row, each state its own quotient state: the rows as they are (grouped by
        # state in order), no copy of the matrix
        idx, g, pt = None, grp, P
        tv = P @ v
        tv += b
        rel_i, tiny_i, v_i = rel, tiny, v[grp]
    else:
        idx = np.arange(len(b)) if active is None else np.flatnonzero(active)
        g = col[grp[idx]]
        order = np.argsort(g, kind="stable")
        idx, g = idx[order], g[order]
        del order
        pt = P[idx]
        tv = pt @ v
        tv += b[idx]
        rel_i, tiny_i, v_i = rel[idx], tiny[idx], v[grp[idx]]
    n_r = len(g)
    seg = np.flatnonzero(np.r_[True, g[1:] != g[:-1]])
    at = g[seg]
    zero = np.zeros(n_r)
    need = _need(tv, zero, v_i, zero, rel_i, tiny_i, upper)[1]
    del tv, zero, v_i
    r = np.where(need > 0.0, 2.0 * need, need)
    del need
    # a state at the top (bottom) of the bounds keeps its value: its rows ask nothing
    # and the direction is 0 there (:func:`_weighted`)
    at_end = (v >= bounds[1]) if upper else (v <= bounds[0])
    ends = at_end[grp] if idx is None else at_end[grp[idx]]
    r[ends] = 0.0
    del ends
    sign = 1.0 + rel_i if upper else 1.0 - rel_i
    if idx is None:
        r_row = r
        pos_of = None
    else:
        r_row = np.zeros(len(b))
        r_row[idx] = r
        pos_of = np.full(len(b), -1, dtype=np.int64)   # each row's place in idx
        pos_of[idx] = np.arange(len(idx))
    rows_q = np.asarray(rows_q).copy()
    seg_len = np.diff(np.append(seg, n_r))
    best_of = SegmentReduce(seg_len)
    e = e.copy()
    ends_q = np.unique(col[at_end])
    e[ends_q] = 0.0

    def step_values(e: np.ndarray) -> np.ndarray:
        y = pt @ (e if idx is None else e[col])
        y *= sign
        y += r
        return y

    for rnd in range(W_ROUNDS + 1):
        if rnd:
            # a step of policy iteration: each quotient state's row of the largest
            # r_c + P_c e, where it beats its current row's
            q = step_values(e)
            top = best_of(q)
            at_top = np.flatnonzero(q == np.repeat(top, seg_len))
            first = at_top[np.searchsorted(at_top, seg)]
            mine = q[rows_q[at] if pos_of is None else pos_of[rows_q[at]]]
            better = top > mine + 1e-9 * np.abs(top)
            del q, at_top
            if not better.any():
                break
            rows_q[at[better]] = first[better] if idx is None else idx[first[better]]
            found = _direction(_quotient_rows(P, rows_q, col, n_q), r_row[rows_q], lin=lin)
            if found is None:
                return None
            e = np.maximum(e, found)
            e[ends_q] = 0.0
            del found
        for _ in range(W_SWEEPS):
            e[at] = np.maximum(e[at], best_of(step_values(e)))
            e[ends_q] = 0.0
        x = _weighted(b, P, grp, rel, tiny, v, e[col], upper=upper, bounds=bounds,
                      active=active, cap=DELTA_CAP)[0]
        if x is not None:
            return x
    return None


def _first_per_group(items: np.ndarray, groups: np.ndarray, key: np.ndarray) -> np.ndarray:
    """Per group present in *groups*, the item of *items* with the smallest *key* (ties:
    the first)."""
    if len(items) == 0:
        return items
    order = np.lexsort((key, groups))
    g = groups[order]
    return items[order[np.r_[True, g[1:] != g[:-1]]]]


def _quotient_rows(P, rows_q: np.ndarray, col: np.ndarray, n: int) -> sp.csr_array:
    """The matrix of the rows *rows_q* (one per quotient state) with the columns merged
    into the quotient's (*col*: each state's quotient state)."""
    m = P[rows_q]
    out = sp.csr_array((m.data, col[m.indices], m.indptr), shape=(len(rows_q), n))
    out.sum_duplicates()
    return out


def _maybe_system(mdp: MDP, maybe: np.ndarray, p1: np.ndarray, mch: np.ndarray,
                  m_idx: np.ndarray, dist: np.ndarray | None = None
                  ) -> tuple[np.ndarray, sp.csr_array, np.ndarray | None]:
    """``(b, P, near)`` of the choices *mch* of the maybe states: ``b[c]`` the probability
    of moving into *p1*, ``P[c, m_idx[t]]`` that of moving to maybe state ``t``, and with
    *dist* (a distance per state, -1: unreachable) ``near[c]`` the smallest distance of
    choice c's successors (int32, the int32 maximum where none has one).

    Built straight from the model's arrays, in blocks of about :data:`_BLOCK` transitions
    of maybe-state choices: no temporary as long as all transitions or all choices of the
    model (no row slice of the model's matrix either).
    """
    indptr = mdp.indptr
    lens = indptr[mch + 1] - indptr[mch]
    n_m = len(mch)
    b = np.empty(n_m)
    it = index_dtype(max(len(m_idx), mdp.n_transitions))
    far = np.iinfo(np.int32).max   # (distances are below the number of states)
    if dist is not None:
        d32 = np.where(dist >= 0, dist, far).astype(np.int32)
        near = np.empty(n_m, dtype=np.int32)
    else:
        d32 = near = None
    # blocks of about _BLOCK transitions
    ends = np.cumsum(lens)
    total = int(ends[-1]) if n_m else 0
    cut = np.searchsorted(ends, np.arange(_BLOCK, total + _BLOCK, _BLOCK))
    del ends
    # the entries in place, at most one per transition (the pages of the unused tail
    # are never touched, so they take no memory)
    indices = np.empty(total, dtype=it)
    data = np.empty(total)
    ptr = np.zeros(n_m + 1, dtype=it)
    pos = 0
    lo = 0
    for hi in np.unique(np.append(np.minimum(cut + 1, n_m), n_m)).tolist():
        if hi <= lo:
            continue
        seg = np.zeros(hi - lo + 1, dtype=np.int64)
        np.cumsum(lens[lo:hi], out=seg[1:])
        t = concat_ranges(indptr[mch[lo:hi]], lens[lo:hi])
        t_succ = mdp.succ[t]
        t_prob = mdp.prob[t]
        del t
        starts = seg[:-1]
        if len(t_succ):
            b[lo:hi] = np.add.reduceat(np.where(p1[t_succ], t_prob, 0.0), starts)
            keep = maybe[t_succ]
            ptr[lo + 1:hi + 1] = np.cumsum(np.add.reduceat(keep, starts, dtype=np.int64)) + pos
            if d32 is not None:
                near[lo:hi] = np.minimum.reduceat(d32[t_succ], starts)
            cnt = int(ptr[hi]) - pos
            indices[pos:pos + cnt] = m_idx[t_succ[keep]]
            data[pos:pos + cnt] = t_prob[keep]
            pos += cnt
        else:
            b[lo:hi] = 0.0
            ptr[lo + 1:hi + 1] = pos
            if near is not None:
                near[lo:hi] = far
        lo = hi
    del lens, d32
    indices, data = indices[:pos], data[:pos]
    return b, sp.csr_array((data, indices, ptr), shape=(n_m, int(maybe.sum()))), near


# --------------------------------------------------------- method "policy"
def _policy_method(mdp: MDP, target: np.ndarray, p0: np.ndarray, p1: np.ndarray, *,
                   minimize: bool, want_policy: bool, bounds: bool = True
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """``(values, lower, upper, policy, iterations)`` by policy iteration on all maybe
    states at once, given the graph-decided sets *p0* and *p1*; without *bounds* the
    certificate is not made (the lower and upper bounds are the values: for a caller
    that certifies itself)."""
    n = mdp.n_states
    maybe = ~p0 & ~p1
    # (int32 during the solve when the choices fit, int64 in the result; the values are
    # made after it: two arrays per state less at the solve's peak)
    policy = mdp.row_starts[:-1].astype(index_dtype(mdp.n_choices))
    cs = mdp.choice_state
    if want_policy:
        _decided_policy(mdp, target, p0, p1, policy, minimize)
    if not maybe.any():
        values = np.where(p1, 1.0, 0.0)
        return values, values.copy(), values.copy(), policy, 0
    ms = np.flatnonzero(maybe)
    k = len(ms)
    # (indices in int32 when they fit: these live through the whole iteration)
    it = index_dtype(max(n, mdp.n_choices))
    m_idx = np.full(n, -1, dtype=it)
    m_idx[ms] = np.arange(k, dtype=it)
    mch = np.flatnonzero(maybe[cs]).astype(it)  # choices of maybe states
    if minimize:   # every policy is proper: start from the one least likely to hit p1 at once
        b_all, p_all, _ = _maybe_system(mdp, maybe, p1, mch, m_idx)
        grp = m_idx[cs[mch]]
        starts = np.searchsorted(grp, np.arange(k, dtype=it))  # contiguous per state
        cur = _group_best(b_all, starts, grp, True)[1]
    else:
        # the distance to prob1 of each choice's nearest successor (the distance to prob1
        # over the maybe states' own transitions: a path from a maybe state to prob1 meets
        # only maybe states before it, since the others cannot reach prob1)
        in_maybe = np.zeros(mdp.n_choices, dtype=bool)
        in_maybe[mch] = True
        dist = attractor_distance(mdp, p1, choices=in_maybe, restrict=maybe | p1)
        del in_maybe
        b_all, p_all, near = _maybe_system(mdp, maybe, p1, mch, m_idx, dist)
        del dist
        grp = m_idx[cs[mch]]
        starts = np.searchsorted(grp, np.arange(k, dtype=it))  # contiguous per state
        # initial proper policy: move closer to prob1 in the graph (position in mch of
        # each maybe state's choice; every maybe state reaches p1); ties: the first
        cur = group_argmin(near, grp, k, near < np.iinfo(np.int32).max)
        del near
    system = _System(b_all, p_all, grp, starts)
    lin = linalg.choose_method(p_all[cur][:, :])  # by the structure of the first policy
    # rows for the iteration's products (a CSR matvec gathers; a CSC one scatters), columns
    # for the LU
    fmt = "csr" if lin == "iterative" else "csc"
    factors: dict = {}
    cur, v, q, iterations = _iterate(system, cur, minimize=minimize, lin=lin, fmt=fmt,
                                     factors=factors, warm=WARM_SWEEPS)
    cur2, v2 = cur, v
    if want_policy and not minimize:
        # among the optimal choices, one closer to prob1 along optimal choices
        fin_choice = _toward(mdp, p1, ms, mch, q >= v[grp] - OPTIMAL_TOLERANCE, mch[cur])
        cur2 = np.searchsorted(mch, fin_choice)
        if not np.array_equal(cur2, cur):
            v2, _a = _evaluate(system, cur2, lin, fmt, v, factors=factors)
            del _a
            if np.any(v2 < v - 1e-9):  # tie-break lost value: keep PI policy
                log.debug("tie-broken policy lost value; keeping the policy-iteration policy")
                cur2, v2 = cur, v
    del q
    policy[ms] = mch[cur2]
    v2 = np.clip(v2, 0.0, 1.0)
    # each row's value b + P x is a sum over the choice's transitions (those into prob1
    # summed into b)
    terms = (mdp.indptr[mch + 1] - mdp.indptr[mch]).astype(np.int64)
    sums = _row_sums(mdp, mch)
    quotient = (None if minimize or mdp.n_choices == mdp.n_states
                else (lambda: _maybe_ecs(mdp, maybe, m_idx, mch)))

    def certify(v2):
        lu = factors if factors.get("policy") is cur2 else None
        return _certify(system, v2, cur2, minimize=minimize, terms=terms, lu=lu, lin=lin,
                        quotient=quotient, sums=sums)

    delta, lo, hi = certify(v2) if bounds else (0.0, v2, v2)
    for rtol, how in ((1e-3 * linalg.RESIDUAL_TOL, "iterative"), (linalg.RESIDUAL_TOL, "direct")):
        if not (delta > 1e-9 and lin == "iterative"):
            break
        # not accurate enough: iterate on, from the answer, to a 1000 times smaller
        # residual (a sparse LU of these chains can take gigabytes), then the LU's answer
        x, _a = _evaluate(system, cur2, how, fmt, v2 if how == "iterative" else None, rtol,
                          factors=factors)
        del _a
        v2 = np.clip(x, 0.0, 1.0)
        delta, lo, hi = certify(v2)
    factors.clear()
    if math.isinf(delta):
        log.info("could not certify the reachability values tightly; a side of the bounds "
                 "is the trivial one")
    del system, b_all, p_all, grp, starts, mch, m_idx, terms, sums
    values = np.where(p1, 1.0, 0.0)
    values[ms] = v2
    lower = values.copy()   # (made here: two arrays per state less during the solve)
    upper = values.copy()
    lower[ms] = lo
    upper[ms] = hi
    return values, lower, upper, policy, iterations


def _row_sums(mdp: MDP, rows: np.ndarray) -> np.ndarray:
    """The probabilities of each choice of *rows* summed in floating point (every choice
    has one transition at least), in blocks of about :data:`_BLOCK` transitions (no
    temporary as long as the model's transitions)."""
    out = np.empty(len(rows))
    lens = (mdp.indptr[rows + 1] - mdp.indptr[rows]).astype(np.int64)
    ends = np.cumsum(lens)
    cut = np.searchsorted(ends, np.arange(_BLOCK, int(ends[-1]) + _BLOCK, _BLOCK)) if len(
        rows) else np.zeros(0, dtype=np.int64)
    lo = 0
    for hi in np.unique(np.append(np.minimum(cut + 1, len(rows)), len(rows))).tolist():
        if hi <= lo:
            continue
        t = concat_ranges(mdp.indptr[rows[lo:hi]], lens[lo:hi])
        seg = np.concatenate([[0], np.cumsum(lens[lo:hi])[:-1]])
        out[lo:hi] = np.add.reduceat(mdp.prob[t], seg)
        lo = hi
    return out


def _maybe_ecs(mdp: MDP, maybe: np.ndarray, m_idx: np.ndarray, mch: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """``(mec, internal)`` of the maximal end components among the maybe states: each
    maybe state's component (-1: none), and per maybe-state choice whether it stays
    inside its component (:func:`_certify`'s *quotient*)."""
    from checker.graph import mec_decomposition

    d = mec_decomposition(mdp, restrict=maybe)
    ms = np.flatnonzero(maybe)
    return np.asarray(d.mec_of_state)[ms].astype(np.int64), np.asarray(d.choices)[mch]


# ---------------------------------------------- methods "topological", "interval"
def _solve_maybe(mdp: MDP, maybe: np.ndarray, X: np.ndarray, policy: np.ndarray,
                 minimize: bool, comps: tuple[int, np.ndarray] | None
                 ) -> tuple[int, int, str]:
    """Fill *X* (value, lower, upper) and *policy* on the maybe states, component layer
    by component layer (*comps*: the maybe states' strongly connected components, from
    :func:`~checker.graph.sccs_within`), or as one group (*comps* None: ``"interval"``);
    returns the value-iteration and policy-iteration steps and the method used."""
    if comps is None:
        return (*_components(mdp, np.flatnonzero(maybe), X, policy, minimize), "interval")
    return _run_layers(mdp, _layers(mdp, maybe, comps, minimize), X, policy, minimize)


#: a layer of single states with at least this many transitions is evaluated as one sparse
#: product for all columns and reduced by a :class:`SegmentReduce` (made once); a smaller
#: one by a gather and ``bincount`` per column (no set-up cost: chains of tiny layers)
LARGE_LAYER = 256


class _Layer:
    """One layer of :func:`_layers`: the components of one state (their states ``one``, the
    transitions of their choices, self-loops with weight 0, with ``succ``, ``w`` and the
    row ``t_choice`` of each, the probability ``leave`` of leaving by each row, rounded
    down and up as ``leave_lo``/``leave_hi`` with the margins ``rel``/``tiny`` of the sums
    out (:func:`_margins`), ``loops`` the rows without a transition out, the global choice
    rows ``ch``, ``starts``/``grp`` of each state's rows) and the states of the larger
    components (``members``)."""

    __slots__ = ("one", "succ", "w", "t_choice", "leave", "leave_lo", "leave_hi", "rel", "tiny",
                 "loops", "ch", "starts", "grp", "members", "minimize", "mat", "best")

    def __init__(self, one, succ, w, t_choice, out_terms, ch, starts, grp, members, minimize):
        self.one, self.succ, self.w, self.t_choice = one, succ, w, t_choice
        self.ch, self.starts, self.grp = ch, starts, grp
        self.members, self.minimize = members, minimize
        leave = np.bincount(t_choice, weights=w, minlength=len(ch))
        self.rel, self.tiny = _margins(out_terms)
        self.loops = leave <= 0.0           # (no transition out: contributes 0)
        self.leave = np.where(self.loops, 1.0, leave)
        self.leave_lo = np.where(self.loops, np.inf, _round_down(leave, self.rel, self.tiny))
        self.leave_hi = np.where(self.loops, np.inf, _round_up(leave, self.rel, self.tiny))
        self.mat = self.best = None
        if len(succ) >= LARGE_LAYER:
            indptr = np.concatenate([[0], np.cumsum(np.bincount(t_choice, minlength=len(ch)))])
            self.mat = sp.csr_array((w, succ, indptr), shape=(len(ch), int(succ.max()) + 1))
            self.best = SegmentReduce(np.diff(np.append(starts, len(ch))), minimize=minimize)

    def row_values(self, X: np.ndarray) -> list[np.ndarray]:
        """``(P_c x_out) / P_c(out)`` of each row, for each column of *X*: the value in
        column 0; in column 1 (a lower bound) the sum rounded down over the leaving
        probability rounded up, one float further down; in column 2 (an upper bound) the
        other way round (infinite where the leaving probability rounds down to 0). A row
        that only loops contributes 0."""
        if self.mat is not None:
            out = self.mat @ X[:self.mat.shape[1]]
            outs = [out[:, c] for c in range(X.shape[1])]
        else:
            n = len(self.ch)
            outs = [np.bincount(self.t_choice, weights=self.w * X[self.succ, c], minlength=n)
                    for c in range(X.shape[1])]
        rel, tiny, loops = self.rel, self.tiny, self.loops
        vals = []
        with np.errstate(divide="ignore", invalid="ignore"):
            for col, out in enumerate(outs):
                if col == 0:
                    val = np.where(loops, 0.0, out / self.leave)
                elif col == 1:
                    val = np.nextafter(_round_down(out, rel, tiny) / self.leave_hi, -np.inf)
                else:
                    val = np.where(loops, 0.0, np.where(
                        self.leave_lo > 0.0,
                        np.nextafter(_round_up(out, rel, tiny) / self.leave_lo, np.inf), np.inf))
                vals.append(val)
        return vals

    def reduce(self, q: np.ndarray) -> np.ndarray:
        if self.best is not None:
            return self.best(q)
        return (np.minimum if self.minimize else np.maximum).reduceat(q, self.starts)


def _layers(mdp: MDP, maybe: np.ndarray, comps: tuple[int, np.ndarray], minimize: bool
            ) -> list[_Layer]:
    """The maybe states' components in layers of a topological order of the component
    graph (:func:`checker.graph.component_layers`). Depends only on the model and *maybe*: a caller solving the
    same states for many right-hand sides (the levels of a reward bound) builds it once
    (for the optimum it is made for: *minimize*)."""
    ms = np.flatnonzero(maybe)
    k = len(ms)
    n_scc, comp = comps
    size = np.bincount(comp, minlength=n_scc)
    local = np.full(mdp.n_states, -1, dtype=np.int64)
    local[ms] = np.arange(k)
    # the transitions among the maybe states
    t_state = np.repeat(mdp.choice_state, np.diff(mdp.indptr))
    inner = maybe[t_state] & maybe[mdp.succ]
    src = local[t_state[inner]]
    dst = local[mdp.succ[inner]]
    del t_state, inner, local
    by_comp = np.argsort(comp, kind="stable")
    comp_start = np.concatenate([[0], np.cumsum(size)])
    layers = []
    for ready in component_layers(n_scc, comp, src, dst, "the maybe states"):
        small = ready[size[ready] == 1]
        big = ready[size[ready] > 1]
        one = by_comp[comp_start[small]]
        members = by_comp[concat_ranges(comp_start[big], size[big])]
        layers.append(_single_layer(mdp, ms[one], ms[members], minimize))
    return layers


def _single_layer(mdp: MDP, states: np.ndarray, members: np.ndarray, minimize: bool) -> _Layer:
    """The :class:`_Layer` of the single-state components *states* and the larger
    components' states *members*."""
    rs = mdp.row_starts
    n_ch = rs[states + 1] - rs[states]
    ch = concat_ranges(rs[states], n_ch)
    owner = np.repeat(states, n_ch)
    t_len = mdp.indptr[ch + 1] - mdp.indptr[ch]
    tr = concat_ranges(mdp.indptr[ch], t_len)
    t_choice = np.repeat(np.arange(len(ch)), t_len)
    succ, prob = mdp.succ[tr], mdp.prob[tr]
    self_loop = succ == owner[t_choice]
    out_terms = t_len - np.bincount(t_choice, weights=self_loop, minlength=len(ch))
    starts, grp = _groups(n_ch)
    return _Layer(states, succ, np.where(self_loop, 0.0, prob), t_choice, out_terms, ch, starts,
                  grp, members, minimize)


def _run_layers(mdp: MDP, layers: list[_Layer], X: np.ndarray, policy: np.ndarray,
                minimize: bool, *, choose: bool = True) -> tuple[int, int, str]:
    """Fill *X* and *policy* on the states of *layers* (:func:`_layers`), layer by layer;
    returns the value-iteration and policy-iteration steps and ``"topological"``.

    Without *choose* the single states' choices are not written into *policy*. *X* may
    have one column (the value alone) when no layer has a larger component (their
    solver needs the three)."""
    sweeps = iterations = 0
    for layer in layers:
        if len(layer.one):
            _single_states(layer, X, policy, choose)
        if len(layer.members):
            sw, pi = _components(mdp, layer.members, X, policy, minimize)
            sweeps, iterations = sweeps + sw, iterations + pi
    return sweeps, iterations, "topological"


def _few_large(size: np.ndarray, k: int) -> bool:
    """Whether components of at least :data:`BIG_COMPONENT` states hold most (a
    :data:`WHOLE_SHARE`) of the *k* maybe states: the layers then buy nothing, and
    interval iteration on them rarely converges, so the maybe states are solved at once
    instead."""
    return bool(size[size >= BIG_COMPONENT].sum() >= WHOLE_SHARE * k)


def _tiny_chain(size: np.ndarray, k: int) -> bool:
    """Whether a Markov chain's *k* maybe states in components of the sizes *size* are few
    (:data:`CHAIN_WHOLE`) and all in tiny components (:data:`CHAIN_TINY`)."""
    return k <= CHAIN_WHOLE and int(size.max(initial=0)) <= CHAIN_TINY


def _whole(mdp: MDP, p0: np.ndarray, p1: np.ndarray, minimize: bool = False
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """The optimum on all maybe states at once, by ``"policy"`` (``"auto"`` when a few
    large components hold most of them)."""
    return _policy_method(mdp, p1, p0, p1, minimize=minimize, want_policy=False)


def _single_states(layer: _Layer, X: np.ndarray, policy: np.ndarray, choose: bool = True
                   ) -> None:
    """Closed form for components of one state: ``max_c (P_c x_out) / P_c(out)`` (``min_c``
    when the layer was made for the minimum; ``P_c(out)`` the probability of leaving the
    state, exactly ``1 - P_c(self)`` when the row sums to 1: so the row normalised), for
    each column of *X* (the value, and the bounds rounded outwards:
    :meth:`_Layer.row_values`); the first optimal choice of the value into *policy* with
    *choose*."""
    for col, q in enumerate(layer.row_values(X)):
        best = layer.reduce(q)
        X[layer.one, col] = np.clip(best, 0.0, 1.0)
        if col == 0 and choose:
            at_best = np.flatnonzero(q == best[layer.grp])
            policy[layer.one] = layer.ch[at_best[np.searchsorted(at_best, layer.starts)]]


def _components(mdp: MDP, states: np.ndarray, X: np.ndarray, policy: np.ndarray,
                minimize: bool) -> tuple[int, int]:
    """Components of several states, solved together: value, optimistic and interval
    iteration on their sub-model, or ``"policy"`` on it when they do not converge soon
    (:func:`_policy_iteration`); returns the value-iteration and policy-iteration steps."""
    k = len(states)
    loc = np.full(mdp.n_states, -1, dtype=np.int64)
    loc[states] = np.arange(k)
    rs = mdp.row_starts
    n_ch = rs[states + 1] - rs[states]
    ch = concat_ranges(rs[states], n_ch)
    t_len = mdp.indptr[ch + 1] - mdp.indptr[ch]
    tr = concat_ranges(mdp.indptr[ch], t_len)
    t_choice = np.repeat(np.arange(len(ch)), t_len)
    succ, prob = mdp.succ[tr], mdp.prob[tr]
    inside = loc[succ] >= 0
    # the constant part of each choice: its transitions out of the group, per column
    c_out = np.column_stack([np.bincount(t_choice, weights=np.where(inside, 0.0, prob * X[succ, c]),
                                         minlength=len(ch)) for c in range(3)])
    m_in = sp.csr_array((prob[inside], (t_choice[inside], loc[succ[inside]])), shape=(len(ch), k))
    best_of = SegmentReduce(n_ch, minimize=minimize)
    c_lo, c_hi = np.ascontiguousarray(c_out[:, 1]), np.ascontiguousarray(c_out[:, 2])
    starts, grp = _groups(n_ch)
    # every row's value is a sum over the choice's transitions: its rounding margins (the
    # row normalised: :func:`_margins`), and per state the largest of its rows' (applied
    # after the best row is taken: the bound of the best row's value is within them)
    sums = np.bincount(t_choice, weights=prob, minlength=len(ch))
    rel, tiny = _margins(t_len, sums)
    down_f, up_f = 1.0 - np.maximum.reduceat(rel, starts), 1.0 + np.maximum.reduceat(rel, starts)
    tiny_s = np.maximum.reduceat(tiny, starts)

    def lower(x):
        """One step of the lower iterate, rounded down: below the exact step, so by
        induction below the least fixpoint (the values)."""
        y = best_of(m_in @ x + c_lo)
        y *= down_f
        y -= tiny_s
        return np.maximum(y, 0.0, out=y)

    def upper(x):
        """One step of the upper iterate, rounded up (and at most 1)."""
        y = best_of(m_in @ x + c_hi)
        y *= up_f
        y += tiny_s
        return np.minimum(y, 1.0, out=y)

    def finish(lo, hi, step):
        x = np.clip(lo, 0.0, 1.0)
        _, first = _group_best(m_in @ x + c_out[:, 0], starts, grp, minimize)
        X[states, 0], X[states, 1], X[states, 2] = x, x, np.clip(hi, 0.0, 1.0)
        policy[states] = ch[first]
        return step, 0

    budget = II_ITERATIONS if k < BIG_COMPONENT else 5 * II_ITERATIONS

    def too_slow(step, now, seen, stop):
        """Would the geometric rate of the last 100 steps miss *stop* within the budget?
        (Counted once the quantity has started to fall below 1/2, or when it has fallen
        by less than a millionth in 100 steps: an end component keeps the upper iterate
        up.)"""
        seen[step] = now
        before = seen.get(step - 100, 1.0)
        if step < 200 or before <= 0.0:
            return False
        if now >= before * (1.0 - 1e-6):
            return True
        if before > 0.5:
            return False
        rate = (now / before) ** 0.01
        return step + np.log(stop / now) / np.log(rate) > budget

    # the lower iterate from 0 until it stops moving; then an upper bound by the
    # certificate of "policy" along the greedy policy (:func:`_component_upper`: a
    # pre-fixpoint just above the lower iterate, as optimistic value iteration guesses,
    # but shaped to fall where it must); else the upper iterate from 1 (interval
    # iteration), and "policy" on the group when that is slow
    lo = np.zeros(k)
    seen: dict[int, float] = {}
    step = 0
    hopeless = False
    while step < budget:
        step += 1
        new = lower(lo)
        if step % 10 == 0:
            # (relative to the group's largest value: far from the target all are tiny)
            moved = float((new - lo).max()) / max(float(new.max()), 1e-300)
            if moved <= STALL:
                lo = new
                break
            if too_slow(step, max(moved, 1e-300), seen, STALL):
                lo = new
                hopeless = True   # (the upper iterate would not do better)
                break
        lo = new
    if not hopeless:
        hi = _component_upper(_System(c_hi, m_in, grp, starts), lo, t_len, sums, minimize)
        if hi is not None:
            return finish(lo, hi, step)
    # every upper iterate from 1 is an upper bound (the values are at most 1)
    hi = np.ones(k)
    seen = {}
    while step < budget and not hopeless:
        step += 1
        lo = lower(lo)
        hi = upper(hi)
        if step % 10:
            continue
        gap = float((hi - lo).max())
        if gap <= GAP:
            return finish(lo, hi, step)
        if too_slow(step, gap, seen, GAP):
            break
    try:
        return step, _policy_iteration(mdp, states, ch, n_ch, t_len, succ, prob, loc, X,
                                       policy, minimize,
                                       _System(c_out[:, 0].copy(), m_in, grp, starts),
                                       (c_lo, c_hi), sums)
    except SolverError as exc:   # a policy's matrix singular in floating point
        log.info("policy iteration on a group of %d states failed (%s); its upper bounds "
                 "are 1", k, exc)
        finish(lo, np.ones(k), step)
        return step, 0


def _component_upper(system: _System, v: np.ndarray, terms: np.ndarray, sums: np.ndarray,
                     minimize: bool) -> np.ndarray | None:
    """An upper bound on a group's values from its lower iterate *v*, by the certificate
    of ``"policy"`` (:func:`_certify`'s upper side) for the greedy policy at *v* in the
    group's *system* (its constants from the upper bounds outside): a pre-fixpoint of
    that policy's operator for the minimum, of the Bellman operator for the maximum
    (without the end components' quotient: a group that needs it goes on to the other
    methods); None when it does not pass."""
    b, P, grp, starts = system
    rel, tiny = _margins(terms, sums)
    cur = _group_best(b + P @ v, starts, grp, minimize)[1]
    pc = P[cur]
    own = (b[cur], pc, np.arange(len(v)), rel[cur], tiny[cur])
    lin = linalg.choose_method(pc)
    e = _direction(pc, _residual(*own, v), lin=lin)
    if minimize:
        return _policy_side(own, v, e, None, lin, upper=True, bounds=(0.0, 1.0))
    return _bellman(system, rel, tiny, v, e, cur, upper=True, bounds=(0.0, 1.0), lin=lin)


def _policy_iteration(mdp, states, ch, n_ch, t_len, succ, prob, loc, X, policy,
                      minimize, system: _System, constants: tuple[np.ndarray, np.ndarray],
                      sums: np.ndarray) -> int:
    """The group by ``"policy"`` on its sub-model, the transitions out of it to gadgets of
    the values outside; then its bounds certified on the group's *system* with the
    constants from the bounds outside (*constants*: lower, upper), by :func:`_certify`."""
    k = len(states)
    outside = loc[succ] < 0
    out_states = np.unique(succ[outside])
    g_id = np.full(mdp.n_states, -1, dtype=np.int64)
    g_id[out_states] = k + np.arange(len(out_states))
    goal, sink = k + len(out_states), k + len(out_states) + 1
    new_succ = np.where(outside, g_id[succ], loc[succ])
    # gadget u: goal with x[u], sink with 1 - x[u] (one branch when x[u] is 0 or 1)
    xv = X[out_states, 0]
    g_succ = np.stack([np.full(len(xv), goal), np.full(len(xv), sink)], axis=1).ravel()
    g_prob = np.stack([xv, 1.0 - xv], axis=1).ravel()
    keep = g_prob > 0.0
    g_len = keep.reshape(-1, 2).sum(axis=1)
    g_succ, g_prob = g_succ[keep], g_prob[keep]
    n_sub = k + len(out_states) + 2
    row_starts = np.concatenate([np.concatenate([[0], np.cumsum(n_ch)]),
                                 len(ch) + 1 + np.arange(len(out_states) + 2)])
    lengths = np.concatenate([t_len, g_len, [1, 1]])
    indptr = np.concatenate([[0], np.cumsum(lengths)])
    sub = MDP.from_trusted_arrays(
        row_starts.astype(index_dtype(len(lengths))),
        indptr.astype(index_dtype(int(indptr[-1]))),
        np.concatenate([new_succ, g_succ, [goal, sink]]).astype(index_dtype(n_sub)),
        np.concatenate([prob, g_prob, [1.0, 1.0]]),
        np.zeros(len(lengths), dtype=np.int32), ("a",))
    tgt = np.zeros(n_sub, dtype=bool)
    tgt[goal] = True
    # the graph sets of the sub-model are known: the group's states are maybe states of
    # the whole model, so (the outside values being positive where the whole model's are)
    # none of them has probability 0 in it; and probability 1 only by rounding of an
    # outside value to 1, where solving it as a maybe state is as good. Checked by one
    # search; the graph precomputation on the sub-model otherwise.
    one = np.zeros(n_sub, dtype=bool)
    one[k:k + len(out_states)] = xv == 1.0
    p0 = prob0e(sub, tgt) if minimize else ~can_reach(sub, tgt)
    if p0[:k].any():
        r = reachability(sub, tgt, minimize=minimize, method="policy", exact=False)
        values, lower, upper, choice, iterations = (r.values, r.lower, r.upper, r.policy,
                                                    r.iterations)
    else:
        values, lower, upper, choice, iterations = _policy_method(
            sub, tgt, p0, tgt | one, minimize=minimize, want_policy=False, bounds=False)
    del lower, upper
    v = np.clip(np.asarray(values[:k]), 0.0, 1.0)
    cur = np.asarray(choice[:k]).astype(np.int64)   # sub-model choice j is ch[j]
    quotient = None if minimize else (lambda: _group_ecs(mdp, states, ch))
    _delta, lo, hi = _certify(system, v, cur, minimize=minimize, terms=t_len,
                              lin=linalg.choose_method(system.P[cur]), quotient=quotient,
                              constants=constants, sums=sums)
    X[states, 0], X[states, 1], X[states, 2] = v, lo, hi
    policy[states] = ch[cur]
    return int(iterations)


def _group_ecs(mdp: MDP, states: np.ndarray, ch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(mec, internal)`` of the maximal end components among the group *states* (its
    choices *ch*), as :func:`_maybe_ecs`."""
    from checker.graph import mec_decomposition

    mask = np.zeros(mdp.n_states, dtype=bool)
    mask[states] = True
    d = mec_decomposition(mdp, restrict=mask)
    return np.asarray(d.mec_of_state)[states].astype(np.int64), np.asarray(d.choices)[ch]
