"""Reachability probabilities: the one engine, for the maximum and the minimum, on MDPs
and Markov chains.

:func:`reachability` gives, at every state, the maximal (or minimal) probability of
reaching a set T, with sound bounds, as PRISM's ``MDPModelChecker.computeReachProbs``
and Storm's ``SparseMdpPrctlHelper`` do:

1. **Graph precomputation, once** (:func:`checker.graph.prob01`): the states of
   probability exactly 0 and exactly 1 (prob0a / prob1e for the maximum, prob0e /
   prob1a for the minimum, one search for a Markov chain). No float is compared with
   0 or 1: these values are exact, and the bounds of every other ("maybe") state
   stay strictly inside (0, 1), whatever the rounding.
2. **A numeric method on the maybe states**, the *method* parameter:

   ``"policy"``
       Policy iteration on all maybe states at once. For the maximum it starts from a
       proper policy (each state takes a choice that moves closer, in the graph, to
       the probability-1 states) and switches a choice only on a strict improvement
       (more than :data:`IMPROVEMENT_THRESHOLD`), so every policy it visits is proper
       and every evaluation a nonsingular sparse linear system; for the minimum every
       policy is proper (the maybe states of the minimum hold no end component: a
       scheduler staying in one would avoid T surely, so its states would be in
       prob0e). Evaluations are sparse LU or BiCGSTAB by structure
       (:mod:`ltlmdp.linalg`); at most :data:`MAX_PI_ITERATIONS` steps.
   ``"topological"``
       The maybe states split into strongly connected components, solved in
       topological order of the component graph, a whole layer of ready components at
       a time (Kahn's algorithm, vectorised), with a value and sound lower and upper
       bounds per state. A component of one state has the closed form
       ``opt_c (P_c x_out) / (1 - P_c(self))`` (monotone, so it maps the bounds of the
       states it leads to onto its own). Larger components of a layer are solved
       together: value iteration from below (sound at every step) until it stops
       moving, then a guess just above it that is checked to be a pre-fixpoint of the
       Bellman operator (an upper bound: "optimistic" value iteration), or else
       interval iteration (an upper iterate from 1 besides, until both are within
       :data:`GAP`). When that has not converged within :data:`II_ITERATIONS` steps
       (slowly mixing components, or end components, which keep the upper iterate up),
       the component is solved by ``"policy"`` on its sub-model, each transition out
       of it going to a two-branch gadget with the value already known (its bounds
       widened by how far the outside bounds are from the outside values: the values
       are 1-Lipschitz in them).
   ``"interval"``
       The component solver of ``"topological"`` on all maybe states as one group
       (value, optimistic and interval iteration, ``"policy"`` when they stall).
   ``"auto"`` (default)
       ``"policy"`` for the maximum on an MDP when the optimal *policy* is asked for
       (its last policy, tie-broken, is proper and optimal by construction), else
       ``"topological"``, except that the maximum goes to ``"policy"`` on all maybe
       states at once when components of :data:`BIG_COMPONENT` states or more hold
       most of them (:func:`_few_large`): the layers then buy nothing and interval
       iteration rarely converges on such components.

3. **Certified bounds** (``"policy"``, also on the sub-models of ``"topological"``):
   for the final values ``v`` and policy σ, the smallest δ = 10^e, e in
   :data:`CERTIFY_EXPONENTS` (-12 to 0), for which ``v - δ`` is a sub-fixpoint and
   ``v + δ`` a super-fixpoint (clipped to [0, 1]): for the maximum ``v - δ`` of σ's
   operator (a lower bound on what σ achieves) and ``v + δ`` of the Bellman operator
   (an upper bound on the maximum, by Knaster-Tarski), for the minimum ``v - δ`` of
   the Bellman operator and ``v + δ`` of σ's. The checks are made in floating point
   with a slack of :data:`CHECK_SLACK`. δ = 1 gives the trivial bounds [0, 1] (logged
   when nothing tighter passes). The bounds of ``"topological"`` and ``"interval"``
   come from their iterates and closed forms (a lower iterate, an upper guess checked
   as above); all are sound up to the floating-point rounding of these computations
   (a few units in the last place, and :data:`CHECK_SLACK` in the checks).

Every question about the probability of reaching a set comes here: ``ltlmdp check
--ltl`` (:func:`checker.maxprob.max_probability`, on the accepting end components of
the product), PRISM properties (:mod:`checker.props`: ``P`` operators of until and
reachability, and LTL path formulas through the product), with the same method choice.

The two numeric cores work on a system ``x = opt_c (b_c + P_c x)`` over the maybe
states (:class:`_System`: the constant vector ``b`` per choice, the choice matrix
``P`` among maybe states, the rows of each state): :func:`_iterate` (policy
iteration) and :func:`_certify` (the bounds; the bound range and the scale of δ are
parameters). An expected-reward objective is the same system with the rewards in
``b`` and the bound range ``[0, inf)`` after its own graph precomputation (the states
that reach T with probability below 1 have an infinite expected reward).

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
from checker.graph import (attractor_distance, can_reach, choices_inside, group_argmin, prob0e,
                           prob01, sccs_within)

__all__ = [
    "ReachResult",
    "reachability",
    "max_reachability",
    "METHODS",
    "CHECK_SLACK",
    "OPTIMAL_TOLERANCE",
    "IMPROVEMENT_THRESHOLD",
    "MAX_PI_ITERATIONS",
    "CERTIFY_EXPONENTS",
    "GAP",
    "II_ITERATIONS",
]

log = logging.getLogger(__name__)

#: the values of *method*
METHODS = ("auto", "policy", "topological", "interval")
#: floating-point slack allowed when checking the fixpoint certificates of the bounds
CHECK_SLACK = 1e-14
#: the half-widths δ = 10**e tried by the certification, smallest first (10**0 = 1: the
#: trivial bounds of a probability)
CERTIFY_EXPONENTS = range(-12, 1)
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
#: the lower iterate has stopped when no value moves by more than this in a step
STALL = 1e-15
#: the upper guess above a stopped lower iterate: relative, and 1e-4 of it absolute
GUESS = 1e-10
#: transitions per block of :func:`_maybe_system`
_BLOCK = 1 << 18


@dataclass(frozen=True, eq=False)
class ReachResult:
    """Optimal reachability probabilities.

    Attributes
    ----------
    values : float per state (exactly 0 on ``prob0``, exactly 1 on ``prob1``)
    lower, upper : sound bounds per state (strictly inside (0, 1) off prob0 and prob1)
    prob0, prob1 : the graph-decided masks of probability 0 and 1
    policy : one choice per state (global choice row): an optimal one on the maybe
        states; with ``policy=True`` also the choices the values do not need (see
        :func:`reachability`), else the first choice on the decided states
    iterations : policy-iteration steps (of all maybe states, or of the components that
        needed it)
    delta : the largest distance from a value to its bounds
    method : the numeric method used (``"policy"``, ``"topological"`` or ``"interval"``;
        ``"auto"`` says which it chose)
    sweeps : value- and interval-iteration steps of the components, summed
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


def reachability(mdp: MDP, target: np.ndarray, *, minimize: bool = False,
                 method: str = "auto", policy: bool = False) -> ReachResult:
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
        if method == "auto" and not minimize and _few_large(
                np.bincount(comps[1], minlength=comps[0]), int(np.count_nonzero(maybe))):
            method, comps = "whole", None
    if method == "whole":
        values, lower, upper, choice, iterations = _whole(mdp, p0, p1)
        used, sweeps = "policy", 0
    elif method == "policy":
        values, lower, upper, choice, iterations = _policy_method(
            mdp, target, p0, p1, minimize=minimize, want_policy=policy)
        used, sweeps = "policy", 0
    else:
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
    lower = np.minimum(lower, values)
    upper = np.maximum(upper, values)
    # not decided by the graph: never surely 0 or 1 (rounding may have reached them)
    lower[maybe] = np.minimum(lower[maybe], np.nextafter(1.0, 0.0))
    upper[maybe] = np.maximum(upper[maybe], np.nextafter(0.0, 1.0))
    delta = float(max((values - lower).max(), (upper - values).max())) if maybe.any() else 0.0
    choice = choice.astype(np.int64, copy=False)
    for a in (values, lower, upper, choice, p0, p1):
        a.setflags(write=False)
    return ReachResult(values, lower, upper, p0, p1, choice, iterations, delta, used, sweeps)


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
           x0: np.ndarray | None = None, rtol: float = linalg.RESIDUAL_TOL) -> np.ndarray:
    """Policy evaluation: LU or BiCGSTAB by structure (:mod:`ltlmdp.linalg`)."""
    try:
        x, _used = linalg.solve(a, b, method=method, x0=x0, rtol=rtol)
    except RuntimeError as exc:  # singular: a policy that is not proper
        raise SolverError(f"policy evaluation failed: {exc}") from None
    return x


def _evaluate(system: _System, cur: np.ndarray, lin: str, fmt: str, x0: np.ndarray | None,
              rtol: float = linalg.RESIDUAL_TOL) -> tuple[np.ndarray, sp.sparray]:
    """The values of the policy *cur* (a row per state), and its matrix ``I - P_cur``."""
    k = len(system.starts)
    a = (sp.identity(k, format=fmt) - system.P[cur]).asformat(fmt)
    return _solve(a, system.b[cur], lin, x0, rtol), a


def _iterate(system: _System, cur: np.ndarray, *, minimize: bool, lin: str, fmt: str,
             relative: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Policy iteration from the proper policy *cur* (a row per state): evaluate, switch
    each state to its best row where that improves by more than
    :data:`IMPROVEMENT_THRESHOLD` (with *relative*, times ``max(1, |value|)``: values
    that are not probabilities, as expected rewards), until nothing does or
    :data:`MAX_PI_ITERATIONS`.

    Returns the last policy, its values, the row values ``q = b + P v`` and the steps.
    """
    v = np.zeros(len(system.starts))
    iterations = 0
    while True:
        iterations += 1
        v, a = _evaluate(system, cur, lin, fmt, v)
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


def _certify(system: _System, v: np.ndarray, cur: np.ndarray, *, minimize: bool,
             bounds: tuple[float, float] = (0.0, 1.0), scale: float = 1.0,
             rounding: bool = False) -> tuple[float, np.ndarray, np.ndarray]:
    """``(δ, lower, upper)``: the smallest δ = scale * 10**e (e in :data:`CERTIFY_EXPONENTS`)
    for which ``v - δ`` and ``v + δ``, clipped to *bounds*, pass the fixpoint checks of
    the module docstring for the policy *cur*; ``inf`` and the whole range if none does.
    *scale* may be a vector (a half-width per state; δ is then that vector). With
    *rounding* the checks have no slack but a bound on the rounding of each row's
    ``b + P x`` (a few units in the last place of ``|b| + P |x|``), so that they hold in
    exact arithmetic (as an expected reward needs: its systems may be so ill-conditioned
    that a fixed slack, times their condition, is no bound at all)."""
    b, P, grp = system.b, system.P, system.grp
    floor, ceiling = bounds
    slack = 0.0 if rounding else CHECK_SLACK
    if rounding:
        width = int(np.max(np.diff(P.indptr), initial=0)) if len(P.indptr) > 1 else 0
        rnd = (width + 4) * 2.0 ** -53
        absb = np.abs(b)

    def row(x: np.ndarray, pol: bool, up: bool) -> np.ndarray:
        """``b + P x`` (rows of the policy, or all), rounded away from the check."""
        bb, pp = (b[cur], P[cur]) if pol else (b, P)
        t = bb + pp @ x
        if not rounding:
            return t
        err = rnd * ((absb[cur] if pol else absb) + pp @ np.abs(x))
        return t + err if up else t - err

    for exp in CERTIFY_EXPONENTS:
        delta = scale * 10.0 ** exp
        lo = np.maximum(v - delta, floor)
        hi = np.minimum(v + delta, ceiling)
        if minimize:   # lo below the Bellman minimum, hi above the policy's operator
            ok = (np.all(row(lo, False, False) >= lo[grp] - slack)
                  and np.all(row(hi, True, True) <= hi + slack))
        else:          # lo below the policy's operator, hi above the Bellman maximum
            ok = (np.all(row(lo, True, False) >= lo - slack)
                  and np.all(row(hi, False, True) <= hi[grp] + slack))
        if ok:
            return delta, lo, hi
    k = len(v)
    return math.inf, np.full(k, floor), np.full(k, ceiling)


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
                   minimize: bool, want_policy: bool
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """``(values, lower, upper, policy, iterations)`` by policy iteration on all maybe
    states at once, given the graph-decided sets *p0* and *p1*."""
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
    cur, v, q, iterations = _iterate(system, cur, minimize=minimize, lin=lin, fmt=fmt)
    cur2, v2 = cur, v
    if want_policy and not minimize:
        # among the optimal choices, one closer to prob1 along optimal choices
        fin_choice = _toward(mdp, p1, ms, mch, q >= v[grp] - OPTIMAL_TOLERANCE, mch[cur])
        cur2 = np.searchsorted(mch, fin_choice)
        if not np.array_equal(cur2, cur):
            v2, _a = _evaluate(system, cur2, lin, fmt, v)
            del _a
            if np.any(v2 < v - 1e-9):  # tie-break lost value: keep PI policy
                log.debug("tie-broken policy lost value; keeping the policy-iteration policy")
                cur2, v2 = cur, v
    del q
    policy[ms] = mch[cur2]
    v2 = np.clip(v2, 0.0, 1.0)
    delta, lo, hi = _certify(system, v2, cur2, minimize=minimize)
    for rtol, how in ((1e-3 * linalg.RESIDUAL_TOL, "iterative"), (linalg.RESIDUAL_TOL, "direct")):
        if not (delta > 1e-9 and lin == "iterative"):
            break
        # not accurate enough: iterate on, from the answer, to a 1000 times smaller
        # residual (a sparse LU of these chains can take gigabytes), then the LU's answer
        x, _a = _evaluate(system, cur2, how, fmt, v2 if how == "iterative" else None, rtol)
        del _a
        v2 = np.clip(x, 0.0, 1.0)
        delta, lo, hi = _certify(system, v2, cur2, minimize=minimize)
    if delta >= 1.0:
        log.warning("could not certify the reachability values; reporting the trivial "
                    "bounds [0, 1]")
    del system, b_all, p_all, grp, starts, mch, m_idx
    values = np.where(p1, 1.0, 0.0)
    values[ms] = v2
    lower = values.copy()   # (made here: two arrays per state less during the solve)
    upper = values.copy()
    lower[ms] = lo
    upper[ms] = hi
    return values, lower, upper, policy, iterations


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
    row ``t_choice`` of each, the probability ``leave`` of leaving by each row, the global
    choice rows ``ch``, ``starts``/``grp`` of each state's rows) and the states of the
    larger components (``members``)."""

    __slots__ = ("one", "succ", "w", "t_choice", "leave", "ch", "starts", "grp", "members",
                 "minimize", "mat", "best")

    def __init__(self, one, succ, w, t_choice, leave, ch, starts, grp, members, minimize):
        self.one, self.succ, self.w, self.t_choice = one, succ, w, t_choice
        self.leave, self.ch, self.starts, self.grp = leave, ch, starts, grp
        self.members, self.minimize = members, minimize
        self.mat = self.best = None
        if len(succ) >= LARGE_LAYER:
            indptr = np.concatenate([[0], np.cumsum(np.bincount(t_choice, minlength=len(ch)))])
            self.mat = sp.csr_array((w, succ, indptr), shape=(len(ch), int(succ.max()) + 1))
            self.best = SegmentReduce(np.diff(np.append(starts, len(ch))), minimize=minimize)

    def row_values(self, X: np.ndarray) -> list[np.ndarray]:
        """``(P_c x_out) / (1 - P_c(self))`` of each row, for each column of *X*."""
        if self.mat is not None:
            out = self.mat @ X[:self.mat.shape[1]]
            return [out[:, c] / self.leave for c in range(X.shape[1])]
        n = len(self.ch)
        return [np.bincount(self.t_choice, weights=self.w * X[self.succ, c], minlength=n)
                / self.leave for c in range(X.shape[1])]

    def reduce(self, q: np.ndarray) -> np.ndarray:
        if self.best is not None:
            return self.best(q)
        return (np.minimum if self.minimize else np.maximum).reduceat(q, self.starts)


def _layers(mdp: MDP, maybe: np.ndarray, comps: tuple[int, np.ndarray], minimize: bool
            ) -> list[_Layer]:
    """The maybe states' components in layers of a topological order of the component
    graph (Kahn's algorithm, vectorised: a layer is every component whose successors are
    all in earlier layers). Depends only on the model and *maybe*: a caller solving the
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
    # edges between components (with multiplicity), grouped by the state entered
    cross = comp[src] != comp[dst]
    e_src, e_dst = comp[src[cross]], dst[cross]
    order = np.argsort(e_dst, kind="stable")
    e_src, e_dst = e_src[order], e_dst[order]
    in_start = np.searchsorted(e_dst, np.arange(k + 1))
    pending = np.bincount(e_src, minlength=n_scc)
    by_comp = np.argsort(comp, kind="stable")
    comp_start = np.concatenate([[0], np.cumsum(size)])
    ready = np.flatnonzero(pending == 0)
    done = 0
    layers = []
    while len(ready):
        small = ready[size[ready] == 1]
        big = ready[size[ready] > 1]
        one = by_comp[comp_start[small]]
        members = by_comp[concat_ranges(comp_start[big], size[big])]
        layers.append(_single_layer(mdp, ms[one], ms[members], minimize))
        batch = np.concatenate([one, members])
        done += len(ready)
        # components that now have every successor solved (only the edges into this layer)
        idx = concat_ranges(in_start[batch], in_start[batch + 1] - in_start[batch])
        hit = e_src[idx]
        if len(hit):
            touched, dec = np.unique(hit, return_counts=True)
            pending[touched] -= dec
            ready = touched[pending[touched] == 0]
        else:
            ready = hit
    if done != n_scc:
        raise InconsistencyError(f"the component graph of the maybe states is not acyclic "
                                 f"({done} of {n_scc} components solved)")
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
    stay = np.bincount(t_choice, weights=np.where(self_loop, prob, 0.0), minlength=len(ch))
    leave = np.where(stay < 1.0, 1.0 - stay, np.inf)       # a pure self-loop contributes 0
    starts, grp = _groups(n_ch)
    return _Layer(states, succ, np.where(self_loop, 0.0, prob), t_choice, leave, ch, starts,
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


def _whole(mdp: MDP, p0: np.ndarray, p1: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """The maximum on all maybe states at once, by ``"policy"`` (``"auto"`` when a few
    large components hold most of them)."""
    return _policy_method(mdp, p1, p0, p1, minimize=False, want_policy=False)


def _single_states(layer: _Layer, X: np.ndarray, policy: np.ndarray, choose: bool = True
                   ) -> None:
    """Closed form for components of one state: ``max_c (P_c x_out) / (1 - P_c(self))``
    (``min_c`` when the layer was made for the minimum), for each column of *X* (value and
    both bounds); the first optimal choice of the value into *policy* with *choose*."""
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

    def finish(lo, hi, step):
        x = np.clip(lo, 0.0, 1.0)
        _, first = _group_best(m_in @ x + c_out[:, 0], starts, grp, minimize)
        X[states, 0], X[states, 1], X[states, 2] = x, x, np.clip(hi, 0.0, 1.0)
        policy[states] = ch[first]
        return step, 0

    budget = II_ITERATIONS if k < BIG_COMPONENT else 5 * II_ITERATIONS

    def too_slow(step, now, seen, stop):
        """Would the geometric rate of the last 100 steps miss *stop* within the budget?
        (Counted once the quantity has started to fall below 1/2, or when it has not
        fallen at all in 100 steps: an end component keeps the upper iterate up.)"""
        seen[step] = now
        before = seen.get(step - 100, 1.0)
        if step < 200 or before <= 0.0:
            return False
        if now >= before:
            return True
        if before > 0.5:
            return False
        rate = (now / before) ** 0.01
        return step + np.log(stop / now) / np.log(rate) > budget

    # the lower iterate from 0 until it stops moving, then a guess just above it that is
    # checked to be a pre-fixpoint (then an upper bound; tried again once the iterate has
    # stopped entirely); else the upper iterate from 1
    lo = np.zeros(k)
    seen: dict[int, float] = {}
    step = 0
    stall = STALL
    hopeless = False
    while step < budget:
        step += 1
        new = best_of(m_in @ lo + c_lo)
        if step % 10 == 0:
            moved = float((new - lo).max())
            if moved <= stall:
                guess = np.minimum(1.0, new * (1.0 + GUESS) + GUESS * 1e-4)
                f_guess = best_of(m_in @ guess + c_hi)
                if bool(np.all(f_guess <= guess + CHECK_SLACK)):
                    return finish(new, np.maximum(f_guess, new), step)
                if stall == 0.0:
                    lo = new
                    break
                stall = 0.0
            elif too_slow(step, max(moved, 1e-300), seen, STALL):
                lo = new
                hopeless = True   # (the upper iterate would not do better)
                break
        lo = new
    hi = np.ones(k)
    seen = {}
    while step < budget and not hopeless:
        step += 1
        lo = best_of(m_in @ lo + c_lo)
        hi = best_of(m_in @ hi + c_hi)
        if step % 10:
            continue
        gap = float((hi - lo).max())
        if gap <= GAP:
            return finish(lo, hi, step)
        if too_slow(step, gap, seen, GAP):
            break
    return step, _policy_iteration(mdp, states, ch, n_ch, t_len, succ, prob, loc, X, policy,
                                   minimize)


def _policy_iteration(mdp, states, ch, n_ch, t_len, succ, prob, loc, X, policy,
                      minimize) -> int:
    """The group by ``"policy"`` on its sub-model, the transitions out of it to gadgets of
    the known values."""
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
        r = reachability(sub, tgt, minimize=minimize, method="policy")
        values, lower, upper, choice, iterations = (r.values, r.lower, r.upper, r.policy,
                                                    r.iterations)
    else:
        values, lower, upper, choice, iterations = _policy_method(
            sub, tgt, p0, tgt | one, minimize=minimize, want_policy=False)
    # the values are 1-Lipschitz in the outside values: widen by their distance to the bounds
    below = float((xv - X[out_states, 1]).max()) if len(xv) else 0.0
    above = float((X[out_states, 2] - xv).max()) if len(xv) else 0.0
    X[states, 0] = np.asarray(values[:k])
    X[states, 1] = np.clip(np.asarray(lower[:k]) - below, 0.0, 1.0)
    X[states, 2] = np.clip(np.asarray(upper[:k]) + above, 0.0, 1.0)
    policy[states] = ch[np.asarray(choice[:k])]   # sub-model choice j is ch[j]
    return int(iterations)
