"""Maximal satisfaction probability of a Rabin condition on a product MDP.

The baseline of Baier & Katoen (Thm. 10.127): for each (generalized) Rabin pair
``(Fin_i, Inf_i)``, the *accepting MECs* are the maximal end components of the
product restricted to states outside ``Fin_i`` that meet every mask of
``Inf_i``. ``Pmax(φ)`` is the maximal probability of reaching their union.

The numeric part is sound in this sense:

1. The states with Pmax = 0 and Pmax = 1 are found by graph algorithms
   (:func:`~checker.graph.prob0a`, :func:`~checker.graph.prob1e`); they are
   exact, no float is compared with 0 or 1.
2. On the remaining states, policy iteration starts from a proper policy (each
   state takes a choice that moves closer to the target in the graph) and
   switches a choice only on a strict improvement, so every policy it visits
   is proper and every evaluation is a nonsingular sparse linear system,
   solved directly (SuperLU).
3. The final values ``v`` are certified: ``v - δ`` is checked to be a
   sub-fixpoint of the final policy's operator (a lower bound on what the
   policy achieves) and ``v + δ`` a super-fixpoint of the Bellman operator
   (an upper bound on Pmax, by Knaster-Tarski), for the smallest δ in
   1e-12, 1e-11, ... that passes. The checks are made in floating point with a
   slack of :data:`CHECK_SLACK`, so the bounds are sound up to that rounding.

The optimal policy is memoryless and deterministic. In an accepting MEC of a
plain pair it takes, in each state, an MEC-internal choice that minimises the
graph distance (inside the MEC) to the pair's Inf set, so the run stays in the
MEC and visits Inf infinitely often with probability 1. Outside, it takes
value-optimal choices (within :data:`OPTIMAL_TOLERANCE`) and breaks ties by the
distance to the target along optimal choices, so the target is actually reached.

For a *generalized* pair (two or more Inf masks) a deterministic memoryless
policy may not exist (it would have to alternate between Inf sets). The value
is still exact; the policy then aims at the first Inf mask and
``MaxProbResult.policy_optimal`` tells, by verifying the policy, whether it
achieves Pmax. Build the product of ``automaton.degeneralize()`` to get an
optimal memoryless policy (``ltlmdp check`` does so).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ltlmdp import linalg
from ltlmdp.util import concat_ranges
from ltlmdp.errors import InconsistencyError, SolverError
from ltlmdp.mdp import MDP, index_dtype
from ltlmdp.product import Product

from checker.graph import (
    MECDecomposition,
    attractor_distance,
    can_reach,
    choices_inside,
    group_argmin,
    _prob1e_from,
    mec_decomposition,
)

__all__ = [
    "MaxProbResult",
    "ReachResult",
    "AcceptingECs",
    "accepting_ecs",
    "max_reachability",
    "max_reachability_from",
    "max_probability",
    "min_probability",
    "expected_steps",
    "CHECK_SLACK",
    "OPTIMAL_TOLERANCE",
]

log = logging.getLogger(__name__)

#: floating-point slack allowed when checking the fixpoint certificates of the bounds
CHECK_SLACK = 1e-14
#: a choice counts as value-optimal if its value is within this of the state's value
OPTIMAL_TOLERANCE = 1e-11
#: policy iteration switches a choice only if it improves by more than this
IMPROVEMENT_THRESHOLD = 1e-13
_MAX_PI_ITERATIONS = 10_000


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


@dataclass(frozen=True, eq=False)
class ReachResult:
    """Maximal reachability probabilities.

    Attributes
    ----------
    values : float per state (exactly 0 on ``prob0``, exactly 1 on ``prob1``)
    lower, upper : sound bounds per state (see the module docstring)
    prob0, prob1 : graph-decided masks of Pmax = 0 and Pmax = 1
    policy : a value-optimal proper choice per state (global choice row)
    iterations : policy-iteration steps
    delta : the certified half-width on the numerically solved states
    """

    values: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    prob0: np.ndarray
    prob1: np.ndarray
    policy: np.ndarray
    iterations: int
    delta: float


def _closer_choice(mdp: MDP, dist: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """Per state, the allowed choice whose nearest successor has the smallest distance (-1: none)."""
    far = np.iinfo(np.int32).max  # unreachable (distances are below the number of states)
    d32 = np.where(dist >= 0, dist, far).astype(np.int32)
    best = np.minimum.reduceat(d32[mdp.succ], mdp.indptr[:-1]) if len(mdp.succ) else np.zeros(
        0, dtype=np.int32)
    return group_argmin(best, mdp.choice_state, mdp.n_states, allowed & (best < far))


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


#: transitions per block of :func:`_maybe_system`
_BLOCK = 1 << 18


def _solve(a: sp.csc_array, b: np.ndarray, method: str = "auto",
           x0: np.ndarray | None = None, rtol: float = linalg.RESIDUAL_TOL) -> np.ndarray:
    """Policy evaluation: LU or BiCGSTAB by structure (:mod:`ltlmdp.linalg`)."""
    try:
        x, _used = linalg.solve(a, b, method=method, x0=x0, rtol=rtol)
    except RuntimeError as exc:  # singular: a policy that is not proper
        raise SolverError(f"policy evaluation failed: {exc}") from None
    return x


def max_reachability(mdp: MDP, target: np.ndarray, *, policy: bool = True) -> ReachResult:
    """Maximal probability of reaching *target*, with an optimal policy and bounds.

    Parameters
    ----------
    mdp : MDP
    target : bool mask over states
    policy : bool
        Also choose the optimal policy's choices that the values do not need: on
        the Pmax = 1 states (a graph search towards the target) and the tie-break
        among value-optimal choices (a graph search and one more evaluation). With
        False, ``policy`` is policy iteration's last policy on the numerically
        solved states and the first choice elsewhere: the values and bounds are the
        same.

    Returns
    -------
    ReachResult
        The policy is only meaningful outside *target* (target states get their
        first choice; callers choose the policy inside the target).
    """
    target = np.asarray(target, dtype=bool)
    reach = can_reach(mdp, target)
    p0 = ~reach                          # prob0a
    p1 = _prob1e_from(mdp, target, reach)  # prob1e, its first round being *reach*
    del reach
    return max_reachability_from(mdp, target, p0, p1, policy=policy)


def max_reachability_from(mdp: MDP, target: np.ndarray, p0: np.ndarray, p1: np.ndarray, *,
                          policy: bool = True) -> ReachResult:
    """:func:`max_reachability` given its graph-decided sets: *p0* the states of Pmax = 0
    (prob0a), *p1* those of Pmax = 1 (prob1e), both exact (the caller has them already)."""
    n = mdp.n_states
    target = np.asarray(target, dtype=bool)
    maybe = ~p0 & ~p1
    want_policy = policy
    # (int32 during the solve when the choices fit, int64 in the result; the values are
    # made after it: two arrays per state less at the solve's peak)
    policy = mdp.row_starts[:-1].astype(index_dtype(mdp.n_choices))
    cs = mdp.choice_state

    if want_policy:
        # prob1 states (not in target): stay in prob1, move closer to the target
        in1 = choices_inside(mdp, p1)
        d1 = attractor_distance(mdp, target, choices=in1, restrict=p1)
        c1 = _closer_choice(mdp, d1, in1 & ~target[cs])
        sel = p1 & ~target & (c1 >= 0)
        policy[sel] = c1[sel]
        del in1, d1, c1, sel

    iterations = 0
    delta = 0.0
    if maybe.any():
        ms = np.flatnonzero(maybe)
        k = len(ms)
        # (indices in int32 when they fit: these live through the whole iteration)
        it = index_dtype(max(n, mdp.n_choices))
        m_idx = np.full(n, -1, dtype=it)
        m_idx[ms] = np.arange(k, dtype=it)
        mch = np.flatnonzero(maybe[cs]).astype(it)  # choices of maybe states
        # (len(mch), k), and the distance to prob1 of each choice's nearest successor
        # (the distance to prob1 over the maybe states' own transitions: a path from a
        # maybe state to prob1 meets only maybe states before it, since the others
        # cannot reach prob1)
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
        v = np.zeros(k)
        method = linalg.choose_method(p_all[cur][:, :])  # by the structure of the first policy
        # rows for the iteration's products (a CSR matvec gathers; a CSC one scatters), columns
        # for the LU
        fmt = "csr" if method == "iterative" else "csc"
        eye = sp.identity(k, format=fmt)
        while True:
            iterations += 1
            a = (eye - p_all[cur]).asformat(fmt)
            v = _solve(a, b_all[cur], method, v)
            q = b_all + p_all @ v
            best = _group_max(q, grp, k, starts)
            improve = q[best] > q[cur] + IMPROVEMENT_THRESHOLD
            if not improve.any() or iterations >= _MAX_PI_ITERATIONS:
                break
            cur = np.where(improve, best, cur)
            del q, best, improve, a   # (not alive during the next factorization)
        cur2, v2 = cur, v
        if want_policy:
            # final choice: among optimal choices, one closer to prob1 along optimal choices
            optimal = q >= v[grp] - OPTIMAL_TOLERANCE
            opt_mask = np.zeros(mdp.n_choices, dtype=bool)
            opt_mask[mch[optimal]] = True
            d_opt = attractor_distance(mdp, p1, choices=opt_mask)
            c_opt = _closer_choice(mdp, d_opt, opt_mask)
            fin_choice = np.where(c_opt[ms] >= 0, c_opt[ms], mch[cur])
            cur2 = np.searchsorted(mch, fin_choice)
            if not np.array_equal(cur2, cur):
                a = (eye - p_all[cur2]).asformat(fmt)
                v2 = _solve(a, b_all[cur2], method, v)
                if np.any(v2 < v - 1e-9):  # tie-break lost value: keep PI policy
                    log.debug("tie-broken policy lost value; keeping the policy-iteration policy")
                    cur2, v2 = cur, v
                    a = (eye - p_all[cur2]).asformat(fmt)
        policy[ms] = mch[cur2]
        v2 = np.clip(v2, 0.0, 1.0)
        values = np.where(p1, 1.0, 0.0)
        values[ms] = v2
        delta, lo, hi = _certify(v2, b_all, p_all, grp, k, starts, cur2)
        if delta > 1e-9 and method == "iterative":
            # not accurate enough: iterate on, from the answer, to a 1000 times smaller
            # residual (a sparse LU of these chains can take gigabytes), then the LU's answer
            x = _solve(a, b_all[cur2], "iterative", v2, rtol=1e-3 * linalg.RESIDUAL_TOL)
            v2 = np.clip(x, 0.0, 1.0)
            values[ms] = v2
            delta, lo, hi = _certify(v2, b_all, p_all, grp, k, starts, cur2)
        if delta > 1e-9 and method == "iterative":
            v2 = np.clip(_solve(a, b_all[cur2], "direct"), 0.0, 1.0)
            values[ms] = v2
            delta, lo, hi = _certify(v2, b_all, p_all, grp, k, starts, cur2)
        if delta >= 1.0:
            log.warning("could not certify the reachability values; reporting the trivial "
                        "bounds [0, 1]")
        del b_all, p_all, grp, starts, mch, m_idx, eye, a
    else:
        values = np.where(p1, 1.0, 0.0)
    policy = policy.astype(np.int64, copy=False)
    lower = values.copy()   # (made here: two arrays per state less during the solve)
    upper = values.copy()
    if maybe.any():
        lower[ms] = lo
        upper[ms] = hi
    for a_ in (values, lower, upper, policy, p0, p1):
        a_.setflags(write=False)
    return ReachResult(values, lower, upper, p0, p1, policy, iterations, delta)


def _group_max(q: np.ndarray, grp: np.ndarray, k: int, starts: np.ndarray) -> np.ndarray:
    """Index (into q) of the largest q per group; ties: the first.

    The groups are contiguous (``starts[g]`` is group g's first element), so this is
    two segment reductions, no sort.
    """
    best = np.maximum.reduceat(q, starts)
    at_best = np.flatnonzero(q == best[grp])
    first = np.searchsorted(at_best, starts)  # the first maximal element of each group
    return at_best[first]


def _certify(v, b_all, p_all, grp, k, starts, cur):
    """Smallest δ such that v-δ and v+δ pass the fixpoint checks (see the module docstring)."""
    for exp in range(-12, 0):
        delta = 10.0 ** exp
        lo = np.maximum(v - delta, 0.0)
        hi = np.minimum(v + delta, 1.0)
        ok_lo = np.all(b_all[cur] + p_all[cur] @ lo >= lo - CHECK_SLACK)
        qh = b_all + p_all @ hi
        ok_hi = np.all(qh <= hi[grp] + CHECK_SLACK)
        if ok_lo and ok_hi:
            return delta, lo, hi
    return 1.0, np.zeros(k), np.ones(k)  # the trivial bounds (the caller says so)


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
                    policy: bool = True) -> MaxProbResult:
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
    reach = max_reachability(mdp, acc.states, policy=policy)
    s0 = mdp.initial
    _check_bounds(reach, s0)
    if not policy:
        return MaxProbResult(
            pmax=float(reach.values[s0]), values=reach.values, lower=float(reach.lower[s0]),
            upper=float(reach.upper[s0]), accepting=acc.states, policy=None,
            expected_steps=math.nan, probability_one=bool(reach.prob1[s0]),
            probability_zero=bool(reach.prob0[s0]), prob0=reach.prob0, prob1=reach.prob1,
            pair_of_state=acc.pair_of_state, policy_optimal=False, iterations=reach.iterations)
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
