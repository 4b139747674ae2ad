"""Expected rewards: the reward accumulated until a set is reached, in total, within k
steps and at step k, and the expected number of steps; the maximum and the minimum over
schedulers, on MDPs and Markov chains, as PRISM and Storm define them.

A reward is collected per step: the state reward of the state left plus the action
reward of the choice taken (:func:`choice_rewards`; PRISM's sum of state and transition
rewards). Every function takes one non-negative reward per choice (the instantaneous
reward takes state rewards, which may be negative) and returns a :class:`RewardResult`
with a value and sound bounds per state; ``inf`` is a value.

The unbounded objectives are computed as probabilities are (:mod:`checker.reach`):

1. **Graph precomputation** (:mod:`checker.graph`, exact): the states of infinite value,
   the states of value 0, the states to solve (the "maybe" states) and the choices they
   may use;

   - *reachability reward* ``F T`` (:func:`reachability_reward`), PRISM's definition:
     infinite where ``T`` is not reached with probability 1 under the optimising
     scheduler -- for the maximum outside prob1A (some scheduler misses ``T``), for the
     minimum outside prob1E (no scheduler reaches it surely); a minimising scheduler
     uses only choices that stay in prob1E. ``T`` has value 0.
   - *total reward* ``C`` (:func:`total_reward`): a Markov chain's value is infinite
     where a bottom SCC with a positive reward can be reached, and 0 in the other bottom
     SCCs; the maximum is infinite where an end component with a positive reward inside
     it can be reached (a scheduler stays there and collects it forever); the minimum is
     finite on prob1E of the end components made of zero-reward choices (there it can
     stay for free), which have value 0.
   - *expected time* (:func:`expected_time`): the reachability reward of 1 per step.

2. **End components of zero reward**, where the least fixpoint from 0 is not the value:
   a minimiser of ``F T`` may not stay in one (it would miss ``T``), a maximiser of
   ``C`` may stop in one (and collect nothing more). Each such maximal end component is
   collapsed into one state of a quotient model (Storm's "eliminate end components"):
   its internal zero-reward choices are dropped, the choices leaving it kept, and, for
   the total reward's maximum, a "stop" choice of reward 0 added. The quotient has no
   end component of zero reward (a minimiser) or none at all (a maximiser), so the
   value is the unique fixpoint of its Bellman operator among proper policies.

3. **The numeric core of the reachability engine** on the quotient, the system
   ``x = opt_c (b_c + P_c x)`` (:class:`checker.reach._System`) with the rewards in
   ``b`` (scaled by a power of two to a largest reward of 1): policy iteration
   (:func:`checker.reach._iterate`, improvements relative to the values) from a proper
   policy (each state a choice that moves closer to the exit in the graph), then the
   certification of :func:`checker.reach._certify` with the bound range ``[0, inf)``
   (the same checks as for probabilities: each allows for its own rounding, the bounds
   lie along the policy's accumulated residual, so that each state's bound is as tight
   as its own neighbourhood allows, whatever the spread of the values). Bounds wider than :data:`TIGHT` relative are made exact by
   policy iteration in rational arithmetic (:func:`checker.exact.policy_iteration_exact`,
   within its limits).

The step-bounded objectives (:func:`cumulative_reward` ``C<=k``, also discounted,
:func:`instantaneous_reward` ``I=k``) are exactly ``k`` steps of vectorised value
iteration, with a bound on their rounding.

No Python loop runs over states: the loops are over policy-iteration and value-iteration
steps.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ltlmdp import linalg
from ltlmdp.errors import InconsistencyError
from ltlmdp.mdp import MDP, index_dtype
from ltlmdp.util import concat_ranges

from checker._segments import SegmentReduce
from checker.graph import (attractor_distance, bottom_sccs, can_reach, choices_inside,
                           component_layers, group_argmin, mec_decomposition, prob01, prob1e)

__all__ = ["RewardResult", "choice_rewards", "state_rewards", "reachability_reward",
           "total_reward", "expected_time", "cumulative_reward", "instantaneous_reward",
           "TIGHT"]

log = logging.getLogger(__name__)

#: bounds whose half-width is at most this times the largest value are tight enough; past
#: it the system is solved again in rational arithmetic (:mod:`checker.exact`, within its
#: limits)
TIGHT = 1e-9
_U = 2.0 ** -53


@dataclass(frozen=True, eq=False)
class RewardResult:
    """Optimal expected rewards.

    Attributes
    ----------
    values : float per state (``inf`` where infinite, exactly 0 where the graph says so)
    lower, upper : sound bounds per state (``inf`` both where the value is infinite)
    infinite : mask of the states of infinite value (by graph)
    method : ``"policy"`` (policy iteration on the maybe states), ``"graph"`` (no state
        left to solve), ``"steps"`` (k steps of value iteration)
    iterations : policy-iteration steps, or value-iteration steps
    delta : the largest distance from a finite value to its bounds
    """

    values: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    infinite: np.ndarray
    method: str
    iterations: int
    delta: float


def choice_rewards(mdp: MDP, name: str) -> np.ndarray:
    """The reward of each choice in the reward structure *name*: the state reward of its
    state plus its action reward (0 for a part the structure does not have)."""
    out = np.zeros(mdp.n_choices)
    if name in mdp.state_rewards:
        out += np.asarray(mdp.state_rewards[name], dtype=np.float64)[mdp.choice_state]
    if name in mdp.action_rewards:
        out += np.asarray(mdp.action_rewards[name], dtype=np.float64)
    return out


def state_rewards(mdp: MDP, name: str) -> np.ndarray:
    """The state rewards of the structure *name* (0 where it has none)."""
    if name in mdp.state_rewards:
        return np.array(mdp.state_rewards[name], dtype=np.float64)
    return np.zeros(mdp.n_states)


def _check_rewards(mdp: MDP, rewards: np.ndarray) -> np.ndarray:
    r = np.asarray(rewards, dtype=np.float64)
    if r.shape != (mdp.n_choices,):
        raise ValueError(f"rewards have shape {r.shape}, expected ({mdp.n_choices},) (one per "
                         "choice)")
    if not np.all(np.isfinite(r)) or np.any(r < 0):
        raise ValueError("rewards must be finite and non-negative")
    return r


# ------------------------------------------------------------------ objectives
def reachability_reward(mdp: MDP, target: np.ndarray, rewards: np.ndarray, *,
                        minimize: bool = False) -> RewardResult:
    """The maximal (or minimal) expected reward accumulated until *target* is reached, at
    every state; infinite where the optimising scheduler misses *target* with positive
    probability (see the module docstring).

    Examples
    --------
    >>> from ltlmdp.mdp import MDPBuilder
    >>> b = MDPBuilder(); _ = b.add_states(3)
    >>> b.add_choice(0, "slow", {0: 0.5, 1: 0.5}); b.add_choice(0, "fast", {1: 1.0})
    >>> b.add_choice(0, "lost", {2: 1.0})
    >>> b.add_choice(1, "x", {1: 1.0}); b.add_choice(2, "x", {2: 1.0})
    >>> m = b.build(); goal = np.array([False, True, False])
    >>> r = reachability_reward(m, goal, np.ones(m.n_choices), minimize=True)
    >>> float(r.values[0]), float(r.values[2])
    (1.0, inf)
    >>> float(reachability_reward(m, goal, np.ones(m.n_choices)).values[0])
    inf
    """
    r = _check_rewards(mdp, rewards)
    target = np.asarray(target, dtype=bool)
    dtmc = mdp.n_choices == mdp.n_states
    minimize = minimize and not dtmc
    # finite: prob1A of the target for the maximum, prob1E for the minimum
    finite = prob01(mdp, target, minimize=not minimize)[1]
    maybe = finite & ~target
    cs = mdp.choice_state
    allowed = maybe[cs] & (choices_inside(mdp, finite) if minimize else True)
    groups = internal = None
    if minimize and maybe.any():
        mec = mec_decomposition(mdp, restrict=maybe, choices=allowed & (r == 0.0))
        if mec.n_mecs:
            groups, internal = mec.mec_of_state, mec.choices
    return _solve(mdp, r, maybe, allowed, ~finite, minimize=minimize, groups=groups,
                  internal=internal)


def expected_time(mdp: MDP, target: np.ndarray, *, minimize: bool = False) -> RewardResult:
    """The maximal (or minimal) expected number of steps until *target* is reached
    (Storm's ``T``): :func:`reachability_reward` of 1 per step."""
    return reachability_reward(mdp, target, np.ones(mdp.n_choices), minimize=minimize)


def total_reward(mdp: MDP, rewards: np.ndarray, *, minimize: bool = False) -> RewardResult:
    """The maximal (or minimal) expected total reward at every state; infinite where it
    diverges (see the module docstring).

    Examples
    --------
    >>> from ltlmdp.mdp import MDPBuilder
    >>> b = MDPBuilder(); _ = b.add_states(3)
    >>> b.add_choice(0, "a", {1: 0.5, 2: 0.5}); b.add_choice(0, "stay", {0: 1.0})
    >>> b.add_choice(1, "x", {1: 1.0}); b.add_choice(2, "x", {2: 1.0})
    >>> m = b.build(); rew = np.array([2.0, 0.0, 0.0, 1.0])   # state 2 pays forever
    >>> total_reward(m, rew).values.tolist(), total_reward(m, rew, minimize=True).values.tolist()
    ([inf, 0.0, inf], [0.0, 0.0, inf])
    """
    r = _check_rewards(mdp, rewards)
    n = mdp.n_states
    cs = mdp.choice_state
    if mdp.n_choices == n:               # a Markov chain: bottom SCCs
        _n, labels, is_bottom = bottom_sccs(mdp)
        bottom = is_bottom[labels]
        paying = np.zeros(len(is_bottom), dtype=bool)
        paying[labels[bottom & (r > 0.0)]] = True      # (choice i is state i's)
        inf = can_reach(mdp, paying[labels] & bottom)
        zero = bottom & ~inf
        maybe = ~inf & ~zero
        return _solve(mdp, r, maybe, maybe[cs], inf, minimize=False)
    if minimize:
        # free end components: made of zero-reward choices; finite where they are reached surely
        free = mec_decomposition(mdp, choices=r == 0.0).states
        finite = prob1e(mdp, free)
        maybe = finite & ~free
        allowed = maybe[cs] & choices_inside(mdp, finite)
        return _solve(mdp, r, maybe, allowed, ~finite, minimize=True)
    mec = mec_decomposition(mdp)
    paying = np.unique(mec.mec_of_state[cs[mec.choices & (r > 0.0)]])
    inf = can_reach(mdp, np.isin(mec.mec_of_state, paying) & mec.states)
    maybe = ~inf
    groups = np.where(maybe, mec.mec_of_state, -1)
    return _solve(mdp, r, maybe, maybe[cs], inf, minimize=False, groups=groups,
                  internal=mec.choices, stop=True)


# ---------------------------------------------------------------- the solve
def _solve(mdp: MDP, r: np.ndarray, maybe: np.ndarray, allowed: np.ndarray, inf: np.ndarray,
           *, minimize: bool, groups: np.ndarray | None = None,
           internal: np.ndarray | None = None, stop: bool = False) -> RewardResult:
    """Values on the *maybe* states with their *allowed* choices (whose successors are maybe
    states or states of value 0), ``inf`` on *inf*, 0 elsewhere. *groups* numbers the end
    components collapsed (``-1``: none; only maybe states count), *internal* marks their
    choices that are dropped, *stop* adds to each a choice of reward 0 that ends the run."""
    n = mdp.n_states
    values = np.where(inf, np.inf, 0.0)
    lower, upper = values.copy(), values.copy()
    ms = np.flatnonzero(maybe)
    method, iterations, delta = "graph", 0, 0.0
    if len(ms):
        cls, n_cls, n_groups = _classes(n, ms, groups)
        q, rows_reward, row_class = _quotient(mdp, r, cls, n_cls, n_groups, allowed,
                                              internal, stop)
        v, lo, hi, iterations, method = _policy_solve(q, rows_reward, row_class, n_cls,
                                                      minimize)
        values[ms], lower[ms], upper[ms] = v[cls[ms]], lo[cls[ms]], hi[cls[ms]]
        fin = np.isfinite(upper[ms])
        delta = float(max(np.max(values[ms] - lower[ms]), np.max(np.where(fin, upper[ms] - values[ms], 0.0))))
    for a in (values, lower, upper, inf):
        a.setflags(write=False)
    _check_bounds(values, lower, upper)
    return RewardResult(values, lower, upper, np.asarray(inf, dtype=bool), method, iterations,
                        delta)


def _classes(n: int, ms: np.ndarray, groups: np.ndarray | None
             ) -> tuple[np.ndarray, int, int]:
    """The state of the quotient of each maybe state (collapsed end components first),
    the number of quotient states and of collapsed components."""
    cls = np.full(n, -1, dtype=np.int64)
    if groups is None:
        cls[ms] = np.arange(len(ms))
        return cls, len(ms), 0
    g = np.asarray(groups)[ms].astype(np.int64)
    in_g = g >= 0
    uniq, inv = np.unique(g[in_g], return_inverse=True)
    cls[ms[in_g]] = inv
    alone = ms[~in_g]
    cls[alone] = len(uniq) + np.arange(len(alone))
    return cls, len(uniq) + len(alone), len(uniq)


def _quotient(mdp: MDP, r: np.ndarray, cls: np.ndarray, n_cls: int, n_groups: int,
              allowed: np.ndarray, internal: np.ndarray | None, stop: bool
              ) -> tuple[MDP, np.ndarray, np.ndarray]:
    """The quotient model: a state per class, one more (``n_cls``) for the exit (value 0,
    a self-loop); the allowed choices of the maybe states that are not internal to a
    collapsed component, rows grouped by class, and with *stop* a row to the exit for
    each component. Returns it, the reward of each row and the class of each row."""
    cs = mdp.choice_state
    keep = allowed & (cls[cs] >= 0)
    if internal is not None:
        keep &= ~np.asarray(internal, dtype=bool)
    ch = np.flatnonzero(keep)
    c_cls = cls[cs[ch]]
    n_stop = n_groups if stop else 0
    row_cls = np.concatenate([c_cls, np.arange(n_stop, dtype=np.int64)])
    order = np.argsort(row_cls, kind="stable")
    row_cls = row_cls[order]
    counts = np.bincount(row_cls, minlength=n_cls)
    if np.any(counts == 0):
        raise InconsistencyError(f"{int(np.count_nonzero(counts == 0))} states of an expected-"
                                 "reward system have no choice left (the graph precomputation "
                                 "and the end components disagree)")
    lens_c = (mdp.indptr[ch + 1] - mdp.indptr[ch]).astype(np.int64)
    t = concat_ranges(mdp.indptr[ch], lens_c)
    succ_c = cls[mdp.succ[t]]
    succ_c = np.where(succ_c >= 0, succ_c, n_cls)          # a state of value 0: the exit
    # the pool of transitions: the kept choices' in their order, then one per stop row;
    # the rows in class order gather their segments from it (no sort of transitions)
    pool_succ = np.concatenate([succ_c, np.full(n_stop, n_cls, dtype=np.int64)])
    pool_prob = np.concatenate([mdp.prob[t], np.ones(n_stop)])
    del t, succ_c
    lens_all = np.concatenate([lens_c, np.ones(n_stop, dtype=np.int64)])
    pool_start = np.concatenate([[0], np.cumsum(lens_all)[:-1]])
    lens = lens_all[order]
    if np.array_equal(order, np.arange(len(order))):
        pick = slice(None)
    else:
        pick = concat_ranges(pool_start[order], lens)
    n_rows = len(order)
    row_starts = np.concatenate([[0], np.cumsum(counts), [n_rows + 1]])
    indptr = np.concatenate([[0], np.cumsum(lens), [int(lens.sum()) + 1]])
    succ = np.concatenate([pool_succ[pick], [n_cls]])
    prob = np.concatenate([pool_prob[pick], [1.0]])
    del pool_succ, pool_prob
    q = MDP.from_trusted_arrays(row_starts.astype(index_dtype(n_rows + 1)),
                                indptr.astype(index_dtype(len(succ))),
                                succ.astype(index_dtype(n_cls + 1)), prob,
                                np.zeros(n_rows + 1, dtype=np.int32), ("a",))
    rew = np.concatenate([r[ch], np.zeros(n_stop)])[order]
    return q, rew, row_cls


def _policy_solve(q: MDP, rew: np.ndarray, row_cls: np.ndarray, k: int, minimize: bool
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, str]:
    """Policy iteration and certification on the quotient (exit: state *k*): on all its
    states at once, or component by component (:func:`_by_components`); values, bounds
    and steps per class, and the method (``"policy"``, ``"topological"``, with
    ``"+exact"`` when solved again in rational arithmetic)."""
    from checker.reach import WARM_SWEEPS, _iterate, _maybe_system, _row_sums, _System

    top = float(rew.max()) if len(rew) else 0.0
    if top == 0.0:
        z = np.zeros(k)
        return z, z.copy(), z.copy(), 0, "policy"
    scale = 2.0 ** math.ceil(math.log2(top))     # exact: b and the values scaled back
    exit_ = np.zeros(k + 1, dtype=bool)
    exit_[k] = True
    it = index_dtype(max(k + 1, q.n_choices))
    m_idx = np.arange(k + 1, dtype=it)
    m_idx[k] = -1
    mch = np.arange(len(rew), dtype=it)
    dist = attractor_distance(q, exit_)
    _, P, near = _maybe_system(q, ~exit_, exit_, mch, m_idx, dist)
    grp = row_cls.astype(it)
    starts = np.searchsorted(grp, np.arange(k, dtype=it))
    cur = group_argmin(near, grp, k, near < np.iinfo(np.int32).max)
    if np.any(cur < 0):
        raise InconsistencyError("a state of an expected-reward system cannot reach the exit "
                                 "(the graph precomputation says it does)")
    system = _System(rew / scale, P, grp, starts)
    lin = linalg.choose_method(P[cur])
    fmt = "csr" if lin == "iterative" else "csc"
    comps = _components(system)
    how = "policy"
    if comps is None:        # a few large components: policy iteration on all at once
        cur, v, _q, iterations = _iterate(system, cur, minimize=minimize, lin=lin, fmt=fmt,
                                          relative=True, warm=WARM_SWEEPS)
    else:
        v, cur, iterations = _by_components(system, comps, cur, minimize)
        how = "topological"
    v = np.maximum(v, 0.0)
    sums = _row_sums(q, mch)
    delta, lo, hi = _bounds(system, v, cur, minimize, lin, sums)
    if lin == "iterative" and not _tight(delta, v):
        from checker.reach import _evaluate

        v = np.maximum(_evaluate(system, cur, "direct", "csc", None)[0], 0.0)
        delta, lo, hi = _bounds(system, v, cur, minimize, "direct", sums)
    if not _tight(delta, v):
        from checker.exact import row_sums_exact

        exact = _exact(system, cur, minimize, row_sums_exact(q.indptr[:len(rew) + 1], q.prob))
        if exact is not None:
            v, lo, hi, steps = exact
            iterations += steps
            how += "+exact"
    if not np.all(np.isfinite(hi)):
        log.warning("could not certify expected-reward values; reporting the bounds [0, inf)")
    return v * scale, lo * scale, hi * scale, iterations, how


def _tight(delta, v: np.ndarray) -> bool:
    return bool(np.all(np.asarray(delta) <= TIGHT * max(float(v.max()), 1e-300)))


def _components(system) -> tuple[int, np.ndarray] | None:
    """The strongly connected components of the system's states (its rows' entries), or
    None when components of at least :data:`checker.reach.BIG_COMPONENT` states hold most
    of them (:func:`checker.reach._few_large`: the order then buys nothing)."""
    from checker.graph import sccs
    from checker.reach import _few_large

    k = len(system.starts)
    P = system.P
    src = np.repeat(system.grp, np.diff(P.indptr))
    g = sp.csr_array((np.ones(len(src), dtype=np.int8), (src, P.indices)), shape=(k, k))
    n, lab = sccs(g)
    if _few_large(np.bincount(lab, minlength=n), k):
        return None
    return n, lab


def _by_components(system, comps: tuple[int, np.ndarray], cur: np.ndarray, minimize: bool
                   ) -> tuple[np.ndarray, np.ndarray, int]:
    """The optimum component by component, in topological order of the component graph, a
    whole layer of ready components at a time (as the reachability engine's
    ``"topological"`` method): a component of one state by its closed form
    ``opt_c (b_c + P_c x_out) / (1 - P_c(self))`` (a pure self-loop of positive reward:
    infinite, never the minimum), the larger ones of a layer together by policy
    iteration (:func:`checker.reach._iterate`) on their rows, what leaves them folded
    into their constants, from *cur* (proper: it stays proper on them). Returns the
    values, the policy (a row per state) and the policy-iteration steps (per layer, the
    steps of its larger components together)."""
    from checker.reach import _group_best, _iterate, _System

    n_comp, lab = comps
    b, P, grp, starts = system
    k = len(starts)
    n_rows = P.shape[0]
    ends = np.append(starts[1:], n_rows)
    size = np.bincount(lab, minlength=n_comp)
    src = np.repeat(grp, np.diff(P.indptr))
    layers = component_layers(n_comp, lab, src, P.indices, "an expected-reward system")
    del src
    by_comp = np.argsort(lab, kind="stable")
    comp_start = np.concatenate([[0], np.cumsum(size)])
    x = np.zeros(k)
    policy = np.asarray(cur, dtype=np.int64).copy()
    iterations = 0
    local = np.full(k, -1, dtype=np.int64)    # (a component's own numbering, reset after it)
    for ready in layers:
        one = by_comp[comp_start[ready[size[ready] == 1]]]
        if len(one):
            n_r = ends[one] - starts[one]
            rows = concat_ranges(starts[one], n_r)
            lens = (P.indptr[rows + 1] - P.indptr[rows]).astype(np.int64)
            idx = concat_ranges(P.indptr[rows], lens)
            row_of = np.repeat(np.arange(len(rows)), lens)
            col, dat = P.indices[idx], P.data[idx]
            own = col == np.repeat(grp[rows], lens)
            out = np.bincount(row_of, weights=np.where(own, 0.0, dat * x[col]), minlength=len(rows))
            stay = np.bincount(row_of, weights=np.where(own, dat, 0.0), minlength=len(rows))
            with np.errstate(divide="ignore", invalid="ignore"):
                val = np.where(stay < 1.0, (b[rows] + out) / (1.0 - stay), np.inf)
            l_starts = np.concatenate([[0], np.cumsum(n_r)[:-1]])
            best, first = _group_best(val, l_starts, np.repeat(np.arange(len(one)), n_r),
                                      minimize)
            x[one] = best
            policy[one] = rows[first]
        many = ready[size[ready] > 1]
        if len(many):   # all of the layer's larger components as one system (no row
            # of one leads into another: each is ready, so what it leads to is solved)
            members = np.sort(by_comp[concat_ranges(comp_start[many], size[many])])
            n_r = ends[members] - starts[members]
            rows = concat_ranges(starts[members], n_r)
            sub = P[rows]
            local[members] = np.arange(len(members))
            inside = local[sub.indices] >= 0
            r_of = np.repeat(np.arange(len(rows)), np.diff(sub.indptr))
            b_sub = b[rows] + np.bincount(r_of[~inside], weights=sub.data[~inside] *
                                          x[sub.indices[~inside]], minlength=len(rows))
            p_in = sp.csr_array((sub.data[inside], (r_of[inside], local[sub.indices[inside]])),
                                shape=(len(rows), len(members)))
            g_sub = np.repeat(np.arange(len(members)), n_r)
            s_sub = np.concatenate([[0], np.cumsum(n_r)[:-1]])
            start_pol = np.searchsorted(rows, policy[members])
            lin = linalg.choose_method(p_in[start_pol])
            pol, v, _q, its = _iterate(_System(b_sub, p_in, g_sub, s_sub), start_pol,
                                       minimize=minimize, lin=lin,
                                       fmt="csr" if lin == "iterative" else "csc", relative=True)
            x[members] = v
            policy[members] = rows[pol]
            iterations += its
            local[members] = -1
    return x, policy, iterations


def _bounds(system, v: np.ndarray, cur: np.ndarray, minimize: bool, lin: str,
            sums: np.ndarray | None = None):
    """``(δ, lower, upper)`` by :func:`checker.reach._certify` (its checks allow for their
    own rounding, the bounds along the policy's accumulated residual), on the system
    scaled by a power of two to a largest value of 1, with the bound range ``[0, inf)``;
    δ is the largest distance from *v* to a bound. Each row's value is its transitions'
    products plus its reward (a state and an action reward summed: two terms); *sums*
    are the rows' probabilities summed in floating point (the rows read as
    distributions, as the reachability engine reads them)."""
    from checker.reach import _certify, _System

    top = float(v.max()) if len(v) else 0.0
    if top <= 0.0:
        return 0.0, v.copy(), v.copy()
    unit = 2.0 ** math.ceil(math.log2(top))
    unit_sys = _System(system.b / unit, system.P, system.grp, system.starts)
    terms = np.diff(system.P.indptr).astype(np.int64) + 2
    d, lo, hi = _certify(unit_sys, v / unit, cur, minimize=minimize, bounds=(0.0, math.inf),
                         terms=terms, lin=lin, sums=sums)
    return d * unit, lo * unit, hi * unit


def _exact(system, cur: np.ndarray, minimize: bool, diag
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int] | None:
    """Policy iteration in rational arithmetic from *cur* (:func:`checker.exact.policy_iteration_exact`,
    within its limits), the rows normalised by their exact probability sums *diag* (the
    rewards multiplied by them, so that only the probabilities are normalised): the
    values rounded to floats and the floats just around them as bounds, or None past a
    limit. For the rare systems floating point cannot solve (haddad-monmege: expected
    times of 2^300)."""
    from fractions import Fraction

    import checker.exact as ex
    from ltlmdp.errors import SolverError

    b = [Fraction(float(r)) * d for r, d in zip(system.b.tolist(), diag)]
    try:
        x, _pol, steps = ex.policy_iteration_exact(system.P, b, system.starts, cur,
                                                   minimize=minimize, diag=diag)
    except ex.ExactLimitError as exc:
        log.debug("no exact solve of an expected-reward system: %s", exc)
        return None
    except SolverError as exc:
        log.debug("the exact solve of an expected-reward system failed: %s", exc)
        return None
    v, lo, hi = ex.float_bounds(x)
    return v, np.maximum(lo, 0.0), hi, steps


def _check_bounds(v: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    ok = (lo >= 0.0) & (lo <= v) & (v <= hi)
    if not np.all(ok):
        bad = int(np.flatnonzero(~ok)[0])
        raise InconsistencyError(f"the bounds of an expected reward cross at state {bad}: lower "
                                 f"{lo[bad]!r}, value {v[bad]!r}, upper {hi[bad]!r}")


# ------------------------------------------------------- step-bounded objectives
#: :meth:`_Steps.run` compares the vector with its copy of this many steps earlier at the
#: checkpoints ``steps - j * _JUMP_EVERY`` and may jump over the remaining steps (a multiple
#: of it, so that a chain of any period dividing it is also covered)
_JUMP_EVERY = 960


class _Steps:
    """``x -> opt_c (r_c + g P_c x)`` for a model, with the rounding bound of a step."""

    def __init__(self, mdp: MDP, minimize: bool) -> None:
        self.matrix = mdp.matrix
        self.abs_matrix = self.matrix   # (probabilities are non-negative)
        self.best = SegmentReduce(np.diff(mdp.row_starts), minimize=minimize)
        sums = np.add.reduceat(mdp.prob, mdp.indptr[:-1]) if mdp.n_transitions else np.zeros(1)
        self.rho = float(np.abs(sums - 1.0).max()) if len(sums) else 0.0
        longest = int(np.diff(mdp.indptr).max()) if mdp.n_choices else 1
        self.eps = (longest + 3) * _U

    def run(self, x: np.ndarray, r: np.ndarray | None, steps: int, g: float = 1.0
            ) -> tuple[np.ndarray, float, int]:
        """*steps* applications from *x*; returns the result, an absolute bound on its
        error (rounding, and the model's row sums' deviation from 1) and the steps done.

        Fewer steps are done when a step leaves the vector unchanged (so would the others;
        looked at every :data:`_SAME_EVERY` steps): the rounding bound covers all *steps*,
        as the exact steps from a floating-point fixpoint may still move by each step's
        rounding, so the steps not done add theirs. Fewer are also done when the remaining
        steps can be jumped (:meth:`_jump`): the operator ``T`` (of the model with rows
        summing to 1) is monotone and ``T(x + c) = T x + g c`` for a constant ``c``, so
        once the last :data:`_JUMP_EVERY` steps moved every state by between ``L`` and
        ``H`` (their exact values, the rounding bounds included), each further block
        moves every state by between ``g^J L`` and ``g^J H``: the values after the rest
        lie in an interval whose centre is returned and whose half-width joins the bound.
        It is taken when that half-width is below the rounding the remaining steps would
        add (by a projection), so a jump never makes the bound much worse.

        The largest ``|x|`` a step's rounding bound needs is bounded a priori from the
        last one looked at (``|x'| <= (|r| + g (1 + rho) |x|)(1 + eps)``), looked at again
        every :data:`_SAME_EVERY` steps."""
        err = 0.0
        done = 0
        steps = int(steps)
        r_top = 0.0 if r is None else float(np.max(np.abs(r), initial=0.0))
        signed = r is not None and bool(np.any(r < 0)) or bool(np.any(x < 0))
        top = (lambda v: float(np.max(np.abs(v) if signed else v, initial=0.0)))
        x_top = top(x)
        mat, best = self.matrix, self.best
        a = g * (1.0 + self.rho)
        grow = 1.0 + self.eps + 8 * _U   # (the bound's own rounding)
        jump = _JUMP_EVERY
        first_check = steps % jump
        snap: tuple[np.ndarray, float, float] | None = None
        block_err = 0.0     # the rounding since the last checkpoint
        while done < steps:
            q = mat @ x
            if g != 1.0:
                q *= g
            if r is not None:
                q += r
            nxt = best(q)
            # |q| <= |r| + g (1 + rho) |x| entrywise: the step's rounding is eps of that
            inc = g * self.rho * x_top + self.eps * (r_top + a * x_top)
            err = g * err * (1.0 + self.rho) + inc
            block_err = g * block_err * (1.0 + self.rho) + inc
            done += 1
            same = done % _SAME_EVERY == 0 and np.array_equal(nxt, x)
            x = nxt
            if done % _SAME_EVERY == 0:
                x_top = top(x)
                if same:
                    break
            else:
                x_top = (r_top + a * x_top) * grow
            if done >= first_check and (steps - done) % jump == 0 and done < steps:
                x_top = top(x)
                if snap is not None:
                    out = self._jump(x, block_err, x_top, snap, (steps - done) // jump, g,
                                     r_top)
                    if out is not None:
                        return out[0], out[1], done
                snap = (x.copy(), err, x_top)
                block_err = 0.0
        rest = steps - done
        if rest > 0:   # e -> a e + b for each step not done (x, hence x_top, unchanged)
            b = g * self.rho * x_top + self.eps * (r_top + a * x_top)
            if a == 1.0:
                err = err + rest * b
            else:
                with np.errstate(over="ignore"):
                    am = float(np.power(a, float(rest)))
                err = am * err + b * ((am - 1.0) / (a - 1.0))
            err *= 1.0 + 4 * _U * (1 + math.log2(rest + 1))   # (the closed form's own rounding)
        return x, err, done

    def _jump(self, x: np.ndarray, block_err: float, x_top: float,
              snap: tuple[np.ndarray, float, float], blocks: int, g: float, r_top: float
              ) -> tuple[np.ndarray, float] | None:
        """The values after *blocks* more blocks of :data:`_JUMP_EVERY` steps from *x* and
        their error bound, or None when the jump would cost more than twice the rounding
        the steps themselves would add (a projection).

        *snap* is ``(y, e, top)``: the vector one block earlier, its error bound and its
        largest entry; *block_err* bounds ``|x - T^J y|`` (the block's own rounding).
        With ``w_j = T^{jJ} y``: ``w_1 - w_0`` lies in ``[L, H]`` (the computed
        differences widened by *block_err* and the subtraction's rounding), hence
        ``w_{1+m} - w_1`` in ``[S L, S H]`` with ``S = sum_{j=1..m} g^{jJ}``; the exact
        values are within ``e`` of ``w_{1+m}`` (``T`` does not expand the sup norm) and
        ``w_1`` within *block_err* of *x*."""
        old, old_err, old_top = snap
        d = x - old
        slack = block_err + 2 * _U * (x_top + old_top)    # (the subtraction's rounding)
        low = float(d.min()) - slack
        high = float(d.max()) + slack
        if not (math.isfinite(low) and math.isfinite(high)):
            return None
        # S = sum_{j=1..blocks} g^(J j) within [s_lo, s_hi]
        if g == 1.0:
            s_lo = s_hi = float(blocks)
        else:
            gj = g ** _JUMP_EVERY
            if 1.0 - gj >= 1e-3:
                s = gj * (1.0 - gj ** blocks) / (1.0 - gj)
                s_lo, s_hi = max(0.0, s * (1 - 1e-9)), min(float(blocks), s * (1 + 1e-9))
            else:
                s_lo, s_hi = 0.0, float(blocks)
        lo = min(low * s_lo, low * s_hi)
        hi = max(high * s_lo, high * s_hi)
        half = 0.5 * (hi - lo) + old_err + block_err
        # the rounding the remaining steps would add, x growing as it did in the last block
        rest = blocks * _JUMP_EVERY
        rate = max(abs(low), abs(high)) / _JUMP_EVERY
        projected = rest * self.eps * (r_top + x_top + 0.5 * rest * rate) + old_err
        if not half <= 2.0 * projected:
            return None
        mid = 0.5 * (lo + hi)
        out = x + mid
        top_out = float(np.max(np.abs(out), initial=0.0))
        # the sum's rounding (half an ulp each) and that of mid and half themselves
        bound = half * (1 + 4 * _U) + 2 * _U * (top_out + abs(mid) + abs(lo) + abs(hi))
        return out, bound


#: :meth:`_Steps.run` looks for a fixpoint every this many steps
_SAME_EVERY = 16


def cumulative_reward(mdp: MDP, rewards: np.ndarray, steps: int, *, minimize: bool = False,
                      discount: float | None = None) -> RewardResult:
    """The maximal (or minimal) expected reward of the first *steps* steps (PRISM's
    ``C<=k``; with *discount* ``g`` the reward of step ``i`` counts ``g**i``, Storm's
    ``C<=k discount=g``), by *steps* steps of value iteration (rewards of any sign)."""
    r = np.asarray(rewards, dtype=np.float64)
    if r.shape != (mdp.n_choices,) or not np.all(np.isfinite(r)):
        raise ValueError("rewards must be finite, one per choice")
    if steps < 0:
        raise ValueError(f"negative step bound {steps}")
    dtmc = mdp.n_choices == mdp.n_states
    st = _Steps(mdp, minimize and not dtmc)
    g = 1.0 if discount is None else float(discount)
    x, err, done = st.run(np.zeros(mdp.n_states), r, steps, g)
    return _stepped(x, err, done, floor=0.0 if np.all(r >= 0) else None)


def instantaneous_reward(mdp: MDP, state_reward: np.ndarray, steps: int, *,
                         minimize: bool = False) -> RewardResult:
    """The maximal (or minimal) expected state reward at step *steps* (PRISM's ``I=k``;
    state rewards only, which may be negative)."""
    w = np.asarray(state_reward, dtype=np.float64)
    if w.shape != (mdp.n_states,) or not np.all(np.isfinite(w)):
        raise ValueError("state rewards must be finite, one per state")
    if steps < 0:
        raise ValueError(f"negative step bound {steps}")
    dtmc = mdp.n_choices == mdp.n_states
    st = _Steps(mdp, minimize and not dtmc)
    x, err, done = st.run(w.copy(), None, steps)
    return _stepped(x, err, done, floor=0.0 if np.all(w >= 0) else None)


def _stepped(x: np.ndarray, err: float, done: int, floor: float | None = 0.0) -> RewardResult:
    values = x if floor is None else np.maximum(x, floor)
    lower = values - err if floor is None else np.maximum(values - err, floor)
    upper = values + err
    if not (np.all(lower <= values) and np.all(values <= upper)):
        raise InconsistencyError("the bounds of a step-bounded expected reward cross")
    for a in (values, lower, upper):
        a.setflags(write=False)
    return RewardResult(values, lower, upper, np.zeros(len(x), dtype=bool), "steps", done, err)
