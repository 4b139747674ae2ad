"""Maximal reachability probabilities, strongly connected component by component.

:func:`max_reachability_scc` computes the same as
:func:`checker.maxprob.max_reachability` (values with sound bounds, the graph-decided
states of probability 0 and 1), faster on models whose states fall into many small
strongly connected components -- deadlines, counters, protocols that move forward:

1. probability 0 and 1 by graph (:func:`~checker.graph.can_reach`,
   :func:`~checker.graph.prob1e`), exact;
2. the other ("maybe") states are split into strongly connected components
   (:func:`scipy.sparse.csgraph.connected_components`) and solved in topological
   order of the component graph, a whole layer of ready components at a time
   (Kahn's algorithm, vectorised), carrying a value and sound lower and upper
   bounds per state: a component of one state has the closed form
   ``max_c (P_c x_out) / (1 - P_c(self))`` (monotone, so it maps the bounds of the
   states it leads to onto its own); the larger components of a layer are solved
   together, first by value iteration from below on their sub-model (sound at every
   step) until it stops moving, then a guess just above it that is checked to be a
   pre-fixpoint of the Bellman operator (so an upper bound; "optimistic" value
   iteration), or else interval iteration (an upper iterate from 1 besides, until
   both are within :data:`GAP`); when that has not converged within
   :data:`II_ITERATIONS` steps (slowly mixing components, or end components, which
   keep the upper iterate up) by :func:`~checker.maxprob.max_reachability` on the
   sub-model, each transition out of it going to a two-branch gadget with the value
   already known (its certified bounds widened by how far the outside bounds are
   from the outside values: the values are 1-Lipschitz in them); for the minimum
   by policy iteration on the component itself (:func:`_policy_iteration_min`).

For the maximum, when components of :data:`BIG_COMPONENT` states or more hold most of
the maybe states (:func:`_few_large`; consensus.6: six components, the largest 152k
states), the layers buy nothing and interval iteration rarely converges on them, so
all maybe states go to :func:`~checker.maxprob.max_reachability_from` at once (on
consensus.6 with K=2 the whole check took 15 s that way against 8 s).

``delta`` of the result is the largest distance from a value to its bounds.

No Python loop runs over states: the loop is over layers of the component graph.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ltlmdp.mdp import MDP, index_dtype
from ltlmdp.util import concat_ranges

from checker.graph import can_reach, prob1e
from checker._segments import SegmentReduce
from checker.maxprob import CHECK_SLACK, ReachResult

__all__ = ["reachability_scc", "max_reachability_scc", "GAP", "II_ITERATIONS"]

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


def _dtmc_prob1(mdp: MDP, target: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """In a Markov chain: the states that reach *target* almost surely (they cannot reach
    a probability-0 state without passing *target*)."""
    return ~can_reach(mdp, p0, restrict=~target) | target


def reachability_scc(mdp: MDP, target: np.ndarray, *, minimize: bool = False) -> ReachResult:
    """Maximal (or, with *minimize*, minimal) probability of reaching *target* at every
    state, with sound bounds (see the module docstring).

    For the minimum the graph-decided sets are :func:`~checker.graph.prob0e` (some
    scheduler avoids the target surely) and :func:`~checker.graph.prob1a`; the other
    states then hold no end component, so both iterates converge to the one fixpoint.
    Bounds stay strictly inside (0, 1) where the graph has not decided 0 or 1, whatever
    the rounding (a probability of 1 - 1e-25 is not reported as surely 1).
    The returned policy is one choice per state: an optimal one on the other states
    (for the values found), the first choice on the decided ones.

    Examples
    --------
    >>> from ltlmdp.mdp import MDPBuilder
    >>> b = MDPBuilder(); _ = b.add_states(4)
    >>> b.add_choice(0, "a", {1: 0.5, 2: 0.5}); b.add_choice(0, "b", {3: 1.0})
    >>> b.add_choice(1, "x", {1: 1.0}); b.add_choice(2, "x", {0: 0.5, 3: 0.5})
    >>> b.add_choice(3, "x", {3: 1.0})
    >>> m = b.build(); goal = np.array([False, True, False, False])
    >>> r = reachability_scc(m, goal)
    >>> round(float(r.values[0]), 12), bool(r.lower[0] <= 2 / 3 <= r.upper[0])
    (0.666666666667, True)
    >>> float(reachability_scc(m, goal, minimize=True).values[0])
    0.0
    """
    from checker.graph import prob0e, prob1a

    n = mdp.n_states
    target = np.asarray(target, dtype=bool)
    dtmc = mdp.n_choices == n
    if minimize and not dtmc:
        p0 = prob0e(mdp, target)
        p1 = prob1a(mdp, target)
    else:
        p0 = ~can_reach(mdp, target)
        p1 = _dtmc_prob1(mdp, target, p0) if dtmc else prob1e(mdp, target)
    maybe = ~p0 & ~p1
    # columns: value, lower bound, upper bound
    X = np.repeat(np.where(p1, 1.0, 0.0)[:, None], 3, axis=1)
    policy = mdp.row_starts[:-1].astype(np.int64)  # (a copy)
    iterations = 0
    if maybe.any():
        iterations = _solve_maybe(mdp, maybe, X, policy, minimize and not dtmc)
    values, lower, upper = (np.ascontiguousarray(X[:, i]) for i in range(3))
    lower = np.minimum(lower, values)
    upper = np.maximum(upper, values)
    # not decided by the graph: never surely 0 or 1 (rounding may have reached them)
    lower[maybe] = np.minimum(lower[maybe], np.nextafter(1.0, 0.0))
    upper[maybe] = np.maximum(upper[maybe], np.nextafter(0.0, 1.0))
    delta = float(max((values - lower).max(), (upper - values).max())) if maybe.any() else 0.0
    for a in (values, lower, upper, policy, p0, p1):
        a.setflags(write=False)
    return ReachResult(values, lower, upper, p0, p1, policy, iterations, delta)


def max_reachability_scc(mdp: MDP, target: np.ndarray) -> ReachResult:
    """:func:`reachability_scc` of the maximum (the signature of
    :func:`checker.maxprob.max_reachability`)."""
    return reachability_scc(mdp, target)


def _solve_maybe(mdp: MDP, maybe: np.ndarray, X: np.ndarray, policy: np.ndarray,
                 minimize: bool) -> int:
    """Fill *X* (value, lower, upper) and *policy* on the maybe states, component layer
    by component layer."""

    ms = np.flatnonzero(maybe)
    k = len(ms)
    local = np.full(mdp.n_states, -1, dtype=np.int64)
    local[ms] = np.arange(k)
    # the sub-graph of the maybe states (transitions that stay among them)
    t_state = np.repeat(mdp.choice_state, np.diff(mdp.indptr))
    inner = maybe[t_state] & maybe[mdp.succ]
    src = local[t_state[inner]]
    dst = local[mdp.succ[inner]]
    g = sp.csr_array((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(k, k))
    n_scc, comp = csgraph.connected_components(g, directed=True, connection="strong")
    size = np.bincount(comp, minlength=n_scc)
    if not minimize and _few_large(size, k):
        del t_state, inner, src, dst, g, comp
        return _whole(mdp, maybe, X, policy)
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
    iterations = 0
    while len(ready):
        small = ready[size[ready] == 1]
        big = ready[size[ready] > 1]
        one = by_comp[comp_start[small]]
        if len(one):
            _single_states(mdp, ms[one], X, policy, minimize)
        members = by_comp[concat_ranges(comp_start[big], size[big])]
        if len(members):
            iterations += _components(mdp, ms[members], X, policy, minimize)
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
        from ltlmdp.errors import InconsistencyError

        raise InconsistencyError(f"the component graph of the maybe states is not acyclic "
                                 f"({done} of {n_scc} components solved)")
    return iterations


def _few_large(size: np.ndarray, k: int) -> bool:
    """Whether components of at least :data:`BIG_COMPONENT` states hold most (a
    :data:`WHOLE_SHARE`) of the *k* maybe states: the layers then buy nothing, and
    interval iteration on them rarely converges (consensus.6: six components, 152k
    states the largest), so the maybe states are solved at once instead."""
    return bool(size[size >= BIG_COMPONENT].sum() >= WHOLE_SHARE * k)


def _whole(mdp: MDP, maybe: np.ndarray, X: np.ndarray, policy: np.ndarray) -> int:
    """The maximum on all maybe states at once, by :func:`checker.maxprob.max_reachability_from`
    (policy iteration from a proper policy, LU solves, certified bounds), before any
    component is solved (so *X* is still 1 exactly on the probability-1 states)."""
    from checker.maxprob import max_reachability_from

    p1 = X[:, 0] == 1.0
    p0 = ~maybe & ~p1
    r = max_reachability_from(mdp, p1, p0, p1, policy=False)
    ms = np.flatnonzero(maybe)
    X[ms, 0] = r.values[ms]
    X[ms, 1] = r.lower[ms]
    X[ms, 2] = r.upper[ms]
    policy[ms] = r.policy[ms]
    return r.iterations


def _segment_best(val: np.ndarray, n_ch: np.ndarray, minimize: bool = False
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Per segment of *n_ch* entries of *val*: its maximum (minimum) and the position of
    its first maximum (minimum)."""
    starts = np.concatenate([[0], np.cumsum(n_ch)[:-1]])
    if minimize:
        best = np.minimum.reduceat(val, starts)
        pos = np.flatnonzero(val <= np.repeat(best, n_ch))
    else:
        best = np.maximum.reduceat(val, starts)
        pos = np.flatnonzero(val >= np.repeat(best, n_ch))
    return best, pos[np.searchsorted(pos, starts)]


def _single_states(mdp: MDP, states: np.ndarray, X: np.ndarray, policy: np.ndarray,
                   minimize: bool) -> None:
    """Closed form for components of one state: ``max_c (P_c x_out) / (1 - P_c(self))``
    (``min_c`` when minimising), for the value and both bounds."""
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
    w = np.where(self_loop, 0.0, prob)
    for col in range(3):
        out = np.bincount(t_choice, weights=w * X[succ, col], minlength=len(ch))
        best, first = _segment_best(out / leave, n_ch, minimize)
        X[states, col] = np.clip(best, 0.0, 1.0)
        if col == 0:
            policy[states] = ch[first]


def _components(mdp: MDP, states: np.ndarray, X: np.ndarray, policy: np.ndarray,
                minimize: bool) -> int:
    """Components of several states, solved together: interval iteration on their
    sub-model, or policy iteration when it does not converge soon (for the maximum; the
    minimum by policy iteration of its own, :func:`_policy_iteration_min`)."""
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

    def finish(lo, hi, step):
        x = np.clip(lo, 0.0, 1.0)
        _, first = _segment_best(m_in @ x + c_out[:, 0], n_ch, minimize)
        X[states, 0], X[states, 1], X[states, 2] = x, x, np.clip(hi, 0.0, 1.0)
        policy[states] = ch[first]
        return step

    budget = II_ITERATIONS if k < BIG_COMPONENT else 5 * II_ITERATIONS

    def too_slow(step, now, seen, stop):
        """Would the geometric rate of the last 100 steps miss *stop* within the budget?
        (Counted only once the quantity has started to fall below 1/2.)"""
        seen[step] = now
        before = seen.get(step - 100, 1.0)
        if step < 200 or before <= 0.0 or before > 0.5:
            return False
        rate = (now / before) ** 0.01
        return rate >= 1.0 or step + np.log(stop / now) / np.log(rate) > budget

    # the lower iterate from 0 until it stops moving, then a guess just above it that is
    # checked to be a pre-fixpoint (then an upper bound; tried again once the iterate has
    # stopped entirely); else the upper iterate from 1
    lo = np.zeros(k)
    seen: dict[int, float] = {}
    step = 0
    stall = STALL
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
                step = budget
                break
        lo = new
    hi = np.ones(k)
    seen = {}
    while step < budget:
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
    if minimize:
        return step + _policy_iteration_min(states, ch, n_ch, m_in, c_out, lo, X, policy)
    return _policy_iteration(mdp, states, ch, n_ch, t_len, succ, prob, loc, X, policy)


def _policy_iteration_min(states, ch, n_ch, m_in, c_out, lo, X, policy) -> int:
    """The minimum on a group by policy iteration, from the greedy policy of the lower
    iterate *lo*.

    The maybe states of the minimum hold no end component (a scheduler could stay in
    it, avoiding the target surely: the states would be in prob0e), so every policy
    leaves the group almost surely and each evaluation is a nonsingular linear system.
    The values are then certified as in :func:`checker.maxprob.max_reachability`, with
    the outside states at their bounds: for the smallest δ in 1e-12, 1e-11, ..., 1,
    ``v - δ`` is a sub-fixpoint of the Bellman minimum over the outside lower bounds (a
    lower bound on the minimum) and ``v + δ`` a super-fixpoint of the final policy's
    operator over the outside upper bounds (an upper bound on what it achieves).
    """
    from checker.maxprob import IMPROVEMENT_THRESHOLD, _solve

    k = len(states)
    c0 = np.ascontiguousarray(c_out[:, 0])
    _, cur = _segment_best(m_in @ np.clip(lo, 0.0, 1.0) + c0, n_ch, True)
    eye = sp.identity(k, format="csc")
    v = np.clip(lo, 0.0, 1.0)
    iterations = 0
    while True:
        iterations += 1
        v = _solve((eye - m_in[cur]).tocsc(), c0[cur], "direct")
        q = m_in @ v + c0
        best, first = _segment_best(q, n_ch, True)
        improve = best < q[cur] - IMPROVEMENT_THRESHOLD
        if not improve.any() or iterations >= 10_000:
            break
        cur = np.where(improve, first, cur)
    v = np.clip(v, 0.0, 1.0)
    c_lo, c_hi = c_out[:, 1], c_out[:, 2]
    lo_v, hi_v = np.zeros(k), np.ones(k)
    for exp in range(-12, 1):
        d = 10.0 ** exp
        lo_t, hi_t = np.maximum(v - d, 0.0), np.minimum(v + d, 1.0)
        if (np.all(_segment_best(m_in @ lo_t + c_lo, n_ch, True)[0] >= lo_t - CHECK_SLACK)
                and np.all(m_in[cur] @ hi_t + c_hi[cur] <= hi_t + CHECK_SLACK)):
            lo_v, hi_v = lo_t, hi_t
            break
    X[states, 0], X[states, 1], X[states, 2] = v, lo_v, hi_v
    policy[states] = ch[cur]
    return iterations


def _policy_iteration(mdp, states, ch, n_ch, t_len, succ, prob, loc, X, policy) -> int:
    """The group by :func:`~checker.maxprob.max_reachability` on its sub-model, the
    transitions out of it to gadgets of the known values."""
    from checker.maxprob import max_reachability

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
    sub = MDP(row_starts=row_starts.astype(index_dtype(len(lengths))),
              indptr=indptr.astype(index_dtype(int(indptr[-1]))),
              succ=np.concatenate([new_succ, g_succ, [goal, sink]]).astype(index_dtype(n_sub)),
              prob=np.concatenate([prob, g_prob, [1.0, 1.0]]),
              choice_action=np.zeros(len(lengths), dtype=np.int32), action_names=("a",),
              labels={}, initial=0)
    tgt = np.zeros(n_sub, dtype=bool)
    tgt[goal] = True
    r = max_reachability(sub, tgt)
    # the values are 1-Lipschitz in the outside values: widen by their distance to the bounds
    below = float((xv - X[out_states, 1]).max()) if len(xv) else 0.0
    above = float((X[out_states, 2] - xv).max()) if len(xv) else 0.0
    X[states, 0] = np.asarray(r.values[:k])
    X[states, 1] = np.clip(np.asarray(r.lower[:k]) - below, 0.0, 1.0)
    X[states, 2] = np.clip(np.asarray(r.upper[:k]) + above, 0.0, 1.0)
    policy[states] = ch[np.asarray(r.policy[:k])]   # sub-model choice j is ch[j]
    return int(r.iterations)
