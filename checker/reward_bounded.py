"""Reward-bounded reachability: ``P(left U^{rew{"r"} ~ b} target)``, maximum or minimum.

Storm's reward-bounded until (QComp's property files write ``F^{rew{"time"}<=d} phi``
or ``F{"time"}<=d phi``) holds on a path if some position ``i`` satisfies *target*,
every earlier position satisfies *left*, and the reward accumulated before ``i`` (the
rewards of the ``i`` steps taken, a step from ``s`` by choice ``c`` earning
``choice_reward[c]``, in which the caller has summed the state reward of ``s`` and
the action reward of ``c``, as PRISM and Storm do) satisfies the bound:

- ``<= d`` (``< d``: ``<= d - 1``) -- the target is reached within the budget;
- ``>= B`` (``> B``: ``>= B + 1``) -- the target is reached at a position where at
  least ``B`` has been accumulated. A target position reached earlier, with less, does
  not end the path: a run goes on through it (where it satisfies *left*) and counts
  only at a later target position. This is Storm's definition (checked against
  stormpy on random models, ``tests/test_reward_bounded.py``).

Rewards must be non-negative integers (a step reward that is not an integer is a
:class:`~ltlmdp.errors.PropertyError`); they and the bound are divided by their greatest
common divisor first.

**The epoch unfolding** (Storm's ``MultiDimensionalRewardUnfolding``, one dimension).
The value at reward level ``e`` (the budget left, or the reward still needed) is
computed for ``e = 0, 1, ..., d`` (or ``B``), each level one reachability problem:
a choice of reward 0 stays in the level, a choice of reward ``r > 0`` leads to level
``e - r``, whose values are known constants (0 below level 0 for an upper bound, the
unbounded ``left U target`` at level 0 and below for a lower bound). Each level is the
system ``x = opt_c (b_c + P_c x)`` over the states that may still reach the target
(``b`` the constants of the lower levels, ``P`` the reward-0 choices), solved by the
component-by-component engine of :mod:`checker.reach` (closed forms for single
states, value / interval iteration and policy iteration on larger components, sound
lower and upper bounds) on one auxiliary model built once for all levels:

- its states are the states solved per level and one *exit* state per (successor,
  reward) of a positive-reward choice, whose values are set, at each level, to the
  values (and bounds) of that successor ``r`` levels below;
- end components of reward-0 choices are removed first, so that the system has one
  fixpoint and every policy leaves the level: for the maximum each such maximal end
  component becomes one state with its members' choices that leave it (from any
  member, any other is reached at no reward with probability 1), for the minimum its
  states have the value 0 (staying in it forever never reaches the target, or never
  collects the reward needed). A Markov chain is treated as the minimum.

The bounds are propagated from level to level (the exits carry the lower and upper
bounds of the level they read), as sound as the engine's (see :mod:`checker.reach`),
and widened at the end by the rounding the closed forms of the layers may have
accumulated over all levels (:func:`_columns`). Which states have probability 0 at every
level is decided by graph: for an upper bound, no path inside *left* reaches the target
with at most ``d`` accumulated (a shortest-path search on the integer rewards); for a
lower bound, no path inside *left* collects ``B`` and then reaches the target (one
backward search per level). Those values are exactly 0.

No Python loop runs over states: the loops are over levels and the engine's
component layers.
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ltlmdp.errors import PropertyError
from ltlmdp.mdp import MDP, index_dtype
from ltlmdp.util import concat_ranges

from checker.graph import can_reach, mec_decomposition, sccs_within
from checker.reach import _layers, _run_layers, reachability

__all__ = ["reward_bounded_reachability", "RELATIONS", "MAX_LEVELS", "MAX_LEVEL_VALUES"]

#: the comparisons of the accumulated reward with the bound
RELATIONS = ("<=", "<", ">=", ">")
#: the most reward levels unfolded (the bound divided by the rewards' common divisor)
MAX_LEVELS = 1_000_000
#: the most values (levels kept x states solved) the unfolding may hold at once
MAX_LEVEL_VALUES = 1 << 27


def reward_bounded_reachability(mdp: MDP, left: np.ndarray, target: np.ndarray,
                                choice_reward: np.ndarray, bound: int, relation: str, *,
                                minimize: bool = False,
                                tail: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The maximal (minimal) probability of ``left U^{reward relation bound} target`` at
    every state, with sound bounds: ``(values, lower, upper)``, float arrays over states.

    Parameters
    ----------
    mdp : MDP (a Markov chain when ``mdp.kind == "dtmc"``; *minimize* is then ignored)
    left, target : bool masks over states
    choice_reward : the reward of each choice (state reward of its state plus its action
        reward), non-negative integers (a float array of integral values is accepted)
    bound : int
    relation : ``"<="``, ``"<"``, ``">="`` or ``">"``
    minimize : the minimum over schedulers instead of the maximum
    tail : the unbounded ``left U target`` (values, lower, upper) of the same optimum,
        if the caller has it (a lower bound needs it; computed here otherwise)

    Raises
    ------
    PropertyError
        A reward that is negative, not finite or not an integer (``not_supported`` for a
        non-integer one), a bound that is not an integer, or an unfolding that would hold
        more than :data:`MAX_LEVEL_VALUES` values.

    Examples
    --------
    >>> from ltlmdp.mdp import MDPBuilder
    >>> b = MDPBuilder(); _ = b.add_states(2)
    >>> b.add_choice(0, "a", {0: 0.5, 1: 0.5}); b.add_choice(1, "a", {1: 1.0})
    >>> m = b.build(); goal = np.array([False, True]); every = np.ones(2, dtype=bool)
    >>> v, lo, hi = reward_bounded_reachability(m, every, goal, np.array([1, 0]), 2, "<=")
    >>> float(v[0]), bool(lo[0] <= 0.75 <= hi[0])
    (0.75, True)
    >>> float(reward_bounded_reachability(m, every, goal, np.array([1, 0]), 2, ">=")[0][0])
    0.5
    """
    n = mdp.n_states
    left = _mask(left, n, "left")
    target = _mask(target, n, "target")
    rew = _integer_rewards(mdp, choice_reward)
    if isinstance(bound, bool) or not isinstance(bound, Integral):
        raise PropertyError(f"the reward bound {bound!r} is not an integer")
    bound = int(bound)
    if relation not in RELATIONS:
        raise ValueError(f"unknown relation {relation!r} (expected one of {', '.join(RELATIONS)})")
    minimize = bool(minimize) and not (mdp.kind == "dtmc" or mdp.n_choices == n)
    g = int(np.gcd.reduce(rew)) if len(rew) else 0
    if relation in ("<=", "<"):
        d = bound if relation == "<=" else bound - 1
        if d < 0:          # even the empty prefix has accumulated more than d
            z = np.zeros(n)
            return _frozen(z), _frozen(z.copy()), _frozen(z.copy())
        if g == 0:         # nothing is ever accumulated: the unbounded until
            return _until(mdp, left, target, minimize, tail)
        return _upper(mdp, left, target, rew // g, d // g, minimize)
    need = bound if relation == ">=" else bound + 1
    if need <= 0:
        return _until(mdp, left, target, minimize, tail)
    if g == 0:             # the reward needed is never collected
        z = np.zeros(n)
        return _frozen(z), _frozen(z.copy()), _frozen(z.copy())
    v0 = _until(mdp, left, target, minimize, tail)
    return _lower(mdp, left, target, rew // g, -(-need // g), minimize, v0)


# ------------------------------------------------------------------ input checks
def _mask(a, n: int, what: str) -> np.ndarray:
    a = np.asarray(a)
    if a.shape != (n,):
        raise ValueError(f"{what} has shape {a.shape}, expected ({n},)")
    return a.astype(bool, copy=False)


def _integer_rewards(mdp: MDP, choice_reward) -> np.ndarray:
    """*choice_reward* as int64, checked: finite, non-negative, integral."""
    r = np.asarray(choice_reward)
    if r.shape != (mdp.n_choices,):
        raise ValueError(f"choice_reward has shape {r.shape}, expected ({mdp.n_choices},)")
    if r.dtype == bool or not (np.issubdtype(r.dtype, np.integer) or np.issubdtype(r.dtype, np.floating)):
        raise PropertyError(f"the rewards of a reward bound must be numbers, not {r.dtype}")
    if np.issubdtype(r.dtype, np.floating):
        bad = np.flatnonzero(~np.isfinite(r) | (r < 0))
        if len(bad):
            c = int(bad[0])
            raise PropertyError(f"reward bound: the reward {float(r[c])!r} of choice {c} (state "
                                f"{int(mdp.choice_state[c])}) is not a finite non-negative number")
        frac = np.flatnonzero(r != np.floor(r))
        if len(frac):
            c = int(frac[0])
            raise PropertyError(
                f"reward bound: the reward {float(r[c])!r} of choice {c} (state "
                f"{int(mdp.choice_state[c])}) is not an integer; reward-bounded properties "
                "need integer rewards (Storm's unfolding)", not_supported=True)
        if len(r) and float(r.max()) >= 2.0 ** 62:
            raise PropertyError(f"reward bound: the reward {float(r.max())!r} is too large")
        return r.astype(np.int64)
    bad = np.flatnonzero(r < 0)
    if len(bad):
        c = int(bad[0])
        raise PropertyError(f"reward bound: the reward {int(r[c])} of choice {c} (state "
                            f"{int(mdp.choice_state[c])}) is negative")
    return r.astype(np.int64)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


# ------------------------------------------------------------------ one level's model
@dataclass(eq=False)
class _Level:
    """The auxiliary model of one level's reachability problem, shared by all levels.

    States: ``k`` solved states (one per state of *maybe*, or per maximal end component
    of reward-0 choices for the maximum), then the exits (one per (successor, reward) of
    a choice that leaves the level, ordered by reward), then ``goal`` (value 1) and
    ``zero`` (value 0). ``qid[s]`` is the solved state of model state *s* (-1: none),
    ``exit_state`` and ``exit_reward`` the successor and reward of each exit.
    """

    mdp: MDP
    k: int
    qid: np.ndarray
    exit_state: np.ndarray
    exit_reward: np.ndarray
    goal: int
    zero: int
    layers: list | None = None

    @property
    def n_exits(self) -> int:
        return len(self.exit_state)

    @property
    def solved(self) -> np.ndarray:
        m = np.zeros(self.mdp.n_states, dtype=bool)
        m[:self.k] = True
        return m


def _level(mdp: MDP, maybe: np.ndarray, goal: np.ndarray, in_level: np.ndarray,
           rew: np.ndarray, cap: int, minimize: bool, collapse: bool) -> _Level:
    """The auxiliary model (:class:`_Level`) of the states *maybe*: a choice in *in_level*
    stays in the level (successors in *maybe*, in *goal* (value 1), or elsewhere (0));
    any other choice of a *maybe* state leads to the exits (successor, ``min(rew, cap)``).
    With *collapse*, the end components of the *in_level* choices are removed first (see
    the module docstring)."""
    n = mdp.n_states
    cs = mdp.choice_state
    maybe = maybe.copy()
    kept = maybe[cs]
    rep = np.arange(n, dtype=np.int64)
    if collapse:
        mec = mec_decomposition(mdp, restrict=maybe, choices=in_level & kept)
        if mec.n_mecs:
            if minimize:
                maybe &= ~mec.states
                kept = maybe[cs]
            else:
                kept &= ~mec.choices
                inside = mec.states
                lab = mec.mec_of_state[inside].astype(np.int64)
                first = np.full(mec.n_mecs, n, dtype=np.int64)
                np.minimum.at(first, lab, np.flatnonzero(inside))
                rep[inside] = first[lab]
                # a component with no choice leaving it keeps the value 0
                has_exit = np.zeros(n, dtype=bool)
                has_exit[rep[cs[kept]]] = True
                maybe &= has_exit[rep]
                kept &= maybe[cs]
    is_rep = np.zeros(n, dtype=bool)
    is_rep[rep[maybe]] = True
    k = int(np.count_nonzero(is_rep))
    qid = np.full(n, -1, dtype=np.int64)
    qid[maybe] = (np.cumsum(is_rep) - 1)[rep[maybe]]        # solved states in state order
    ch = np.flatnonzero(kept)
    ch = ch[np.argsort(qid[cs[ch]], kind="stable")]       # rows grouped by solved state
    n_ch = np.bincount(qid[cs[ch]], minlength=k)
    lens = (mdp.indptr[ch + 1] - mdp.indptr[ch]).astype(np.int64)
    t = np.repeat(np.arange(len(ch)), lens)
    tr = concat_ranges(mdp.indptr[ch], lens)
    succ = mdp.succ[tr].astype(np.int64)
    prob = mdp.prob[tr]
    stays = in_level[ch][t]
    # exits: (reward, successor) of the transitions of choices that leave the level
    r_t = np.minimum(rew[ch][t], cap)
    ex_keys, ex_of = _unique_inverse(r_t[~stays] * n + succ[~stays])
    exit_state, exit_reward = ex_keys % n, ex_keys // n
    n_ex = len(ex_keys)
    goal_id, zero_id = k + n_ex, k + n_ex + 1
    col = np.empty(len(succ), dtype=np.int64)
    col[~stays] = k + ex_of
    s_in = succ[stays]
    col[stays] = np.where(qid[s_in] >= 0, qid[s_in], np.where(goal[s_in], goal_id, zero_id))
    n_aux = k + n_ex + 2
    m = sp.csr_array((prob, (t, col)), shape=(len(ch), n_aux))   # (duplicates summed)
    m.sort_indices()
    lengths = np.concatenate([np.diff(m.indptr), np.ones(n_ex + 2, dtype=np.int64)])
    row_starts = np.concatenate([[0], np.cumsum(np.concatenate([n_ch, np.ones(n_ex + 2, dtype=np.int64)]))])
    indptr = np.concatenate([[0], np.cumsum(lengths)])
    loops = np.arange(k, n_aux)
    n_rows = len(ch) + n_ex + 2
    aux = MDP.from_trusted_arrays(
        row_starts.astype(index_dtype(n_rows)),
        indptr.astype(index_dtype(int(indptr[-1]))),
        np.concatenate([m.indices, loops]).astype(index_dtype(n_aux)),
        np.concatenate([m.data, np.ones(len(loops))]),
        np.zeros(n_rows, dtype=np.int32), ("a",))
    return _Level(aux, k, qid, exit_state, exit_reward, goal_id, zero_id)


def _unique_inverse(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(a, return_inverse=True)`` by one stable sort (numpy's own is several
    times slower on millions of integers)."""
    order = np.argsort(a, kind="stable")
    s = a[order]
    new = np.ones(len(s), dtype=bool)
    new[1:] = s[1:] != s[:-1]
    inv = np.empty(len(a), dtype=np.int64)
    inv[order] = np.cumsum(new) - 1
    return s[new], inv


class _Unfolding:
    """The levels of one reward bound on one :class:`_Level`: the values of the last
    levels (a ring of ``depth`` levels over the solved states), the exits' values at
    each level read from it, the solve of a level.

    *low* is the values (rows: exits; columns: value, lower, upper) of the exits that read
    a level below the first one solved (*first*): 0 for an upper bound, the unbounded
    until for a lower bound. With *one_column* only the value is computed (every bound
    equal to it: closed forms only, from exact inputs), the bounds being the value.
    """

    def __init__(self, lev: _Level, goal: np.ndarray, first: int, low: np.ndarray,
                 minimize: bool) -> None:
        self.lev = lev
        self.first = first
        self.minimize = minimize
        k, n_ex = lev.k, lev.n_exits
        if k:
            solved = lev.solved
            lev.layers = _layers(lev.mdp, solved, sccs_within(lev.mdp, solved), minimize)
        tight = bool(np.array_equal(low[:, 0], low[:, 1]) and np.array_equal(low[:, 0], low[:, 2]))
        self.cols = 1 if tight and not any(len(x.members) for x in (lev.layers or ())) else 3
        self.low = np.ascontiguousarray(low[:, :self.cols])
        self.depth = max(1, int(lev.exit_reward.max(initial=1)))
        if self.depth * (k + 2) * self.cols > MAX_LEVEL_VALUES:
            raise PropertyError(
                f"reward bound: the unfolding would keep {self.depth} levels of {k} states "
                f"({self.depth * (k + 2) * self.cols} values, more than {MAX_LEVEL_VALUES})")
        # rows of the ring: the solved states, then a row of ones (goal) and of zeros
        self.ring = np.zeros((self.depth, k + 2, self.cols))
        self.ring[:, k] = 1.0
        t = lev.exit_state
        self.row = np.where(lev.qid[t] >= 0, lev.qid[t], np.where(goal[t], k, k + 1))
        # the exits by reward: one block per distinct reward
        rewards, starts = np.unique(lev.exit_reward, return_index=True)
        self.blocks = list(zip(rewards.tolist(), starts.tolist(),
                               np.append(starts[1:], n_ex).tolist()))
        self.X = np.zeros((lev.mdp.n_states, self.cols))
        self.X[lev.goal] = 1.0
        self.same = 0            # consecutive levels equal to the one before

    def solve(self, e: int) -> np.ndarray:
        """The solved states' values at level *e* (all lower levels done), kept in the ring."""
        lev, X, k = self.lev, self.X, self.lev.k
        ex = X[k:k + lev.n_exits]
        for r, lo, hi in self.blocks:
            if e - r < self.first:
                ex[lo:hi] = self.low[lo:hi]
            else:
                ex[lo:hi] = self.ring[(e - r) % self.depth, self.row[lo:hi]]
        if k:
            policy = np.zeros(lev.mdp.n_states, dtype=np.int64)
            _run_layers(lev.mdp, lev.layers, X, policy, self.minimize, choose=False)
        return X[:k]

    def keep(self, e: int, values: np.ndarray) -> bool:
        """Store level *e*'s *values*; True when the last ``depth + 1`` levels are equal and
        every exit read one of them: every later level is then equal too (it solves the
        same system)."""
        slot = self.ring[e % self.depth, :self.lev.k]
        prev = self.ring[(e - 1) % self.depth, :self.lev.k]
        same = e > self.first and np.array_equal(values, prev)
        self.same = self.same + 1 if same else 0
        slot[...] = values
        top = self.depth if not self.blocks else self.blocks[-1][0]
        return self.same >= self.depth and e - top >= self.first

    def columns(self, values: np.ndarray) -> np.ndarray:
        """*values* with the three columns value, lower, upper."""
        return values if self.cols == 3 else np.repeat(values, 3, axis=1)


def _full(lev: _Level, X: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Values (columns: value, lower, upper) over the model's states: 1 on *goal*, the
    solved values on the solved states, 0 elsewhere."""
    n = len(lev.qid)
    out = np.zeros((n, 3))
    out[goal] = 1.0
    on = lev.qid >= 0
    out[on] = X[lev.qid[on]]
    return out


# ------------------------------------------------------------------ the two unfoldings
def _until(mdp: MDP, left: np.ndarray, target: np.ndarray, minimize: bool,
           tail) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unbounded ``left U target``: *tail*, or the reachability engine on the model
    with the states outside *left* (or in *target*) made absorbing."""
    if tail is not None:
        out = tuple(np.array(np.asarray(a, dtype=np.float64)) for a in tail)
        if len(out) != 3 or any(a.shape != (mdp.n_states,) for a in out):
            raise ValueError("tail must be three arrays over states")
        return tuple(_frozen(a) for a in out)
    maybe = left & ~target
    lev = _level(mdp, maybe, target, np.ones(mdp.n_choices, dtype=bool),
                 np.zeros(mdp.n_choices, dtype=np.int64), 0, minimize, collapse=False)
    goal = np.zeros(lev.mdp.n_states, dtype=bool)
    goal[lev.goal] = True
    r = reachability(lev.mdp, goal, minimize=minimize)
    X = np.stack([r.values[:lev.k], r.lower[:lev.k], r.upper[:lev.k]], axis=1)
    return _columns(_full(lev, X, target))


def _check_levels(levels: int) -> None:
    if levels > MAX_LEVELS:
        raise PropertyError(f"reward bound: {levels} reward levels to unfold (more than "
                            f"{MAX_LEVELS}; the bound divided by the rewards' common divisor)")


def _upper(mdp: MDP, left: np.ndarray, target: np.ndarray, rew: np.ndarray, d: int,
           minimize: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``left U^{<= d} target`` by levels 0..d (the budget left)."""
    _check_levels(d + 1)
    dist = _reward_distance(mdp, left & ~target, target, rew, d)
    maybe = left & ~target & (dist <= d)
    lev = _level(mdp, maybe, target, rew == 0, rew, d + 1, minimize, collapse=True)
    unf = _Unfolding(lev, target, 0, np.zeros((lev.n_exits, 3)), minimize)
    # the solved states with no path within budget e are exactly 0 at level e
    q_dist = np.full(lev.k, np.iinfo(np.int64).max)
    on = lev.qid >= 0
    np.minimum.at(q_dist, lev.qid[on], dist[on])
    by_dist = np.argsort(q_dist, kind="stable")
    sorted_dist = q_dist[by_dist]
    last_zero = int(sorted_dist[-1]) if lev.k else 0     # (no state is zeroed from here on)
    X = np.zeros((lev.k, unf.cols))
    e = -1
    for e in range(d + 1):
        X = unf.solve(e)
        X[by_dist[np.searchsorted(sorted_dist, e, side="right"):]] = 0.0
        if unf.keep(e, X) and e >= last_zero:
            break      # the last levels are equal: so is every later one
    return _columns(_full(lev, unf.columns(X), target), (e + 1) * len(lev.layers or ()))


def _lower(mdp: MDP, left: np.ndarray, target: np.ndarray, rew: np.ndarray, need: int,
           minimize: bool, v0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``left U^{>= need} target`` by levels 1..need (the reward still needed); level 0
    (and below) is the unbounded until *v0*."""
    _check_levels(need)
    n = mdp.n_states
    reach_t = can_reach(mdp, target, restrict=left | target)
    maybe = left & reach_t
    lev = _level(mdp, maybe, np.zeros(n, dtype=bool), rew == 0, rew, need, minimize,
                 collapse=True)
    V0 = np.stack(v0, axis=1)
    unf = _Unfolding(lev, np.zeros(n, dtype=bool), 1, V0[lev.exit_state], minimize)
    # by graph, per level: which solved states can still collect what is needed and then
    # reach the target (at level 0 and below: reach it at all)
    pos_ring = np.zeros((unf.depth, lev.k + 2), dtype=bool)
    pos0 = reach_t[lev.exit_state]
    X = np.zeros((lev.k, unf.cols))
    for e in range(1, need + 1):
        ex_pos = np.empty(lev.n_exits, dtype=bool)
        for r, lo, hi in unf.blocks:
            ex_pos[lo:hi] = pos0[lo:hi] if e - r < 1 else pos_ring[(e - r) % unf.depth, unf.row[lo:hi]]
        X = unf.solve(e)
        pos = _positive(lev, ex_pos)
        X[~pos] = 0.0                            # the reward needed cannot be collected
        pos_ring[e % unf.depth, :lev.k] = pos
        unf.keep(e, X)
    return _columns(_full(lev, unf.columns(X), np.zeros(n, dtype=bool)),
                    need * len(lev.layers or ()))


def _positive(lev: _Level, exit_positive: np.ndarray) -> np.ndarray:
    """The solved states of *lev* from which some path of the level reaches an exit of
    *exit_positive* (a graph search on the auxiliary model)."""
    tgt = np.zeros(lev.mdp.n_states, dtype=bool)
    tgt[lev.k:lev.k + lev.n_exits] = exit_positive
    if not tgt.any():
        return np.zeros(lev.k, dtype=bool)
    return can_reach(lev.mdp, tgt, restrict=lev.solved | tgt)[:lev.k]


def _columns(full: np.ndarray, steps: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, lower and upper bound as arrays; with *steps* (the layer solves of the
    unfolding) the bounds widened by the rounding those closed forms may accumulate,
    :data:`ltlmdp.linalg.ROUNDING` each (values in [0, 1]; each closed form averages its
    inputs, so their errors add up, they do not grow), except where a value is exactly 0
    or 1 (decided by graph, or the target)."""
    v, lo, hi = (np.ascontiguousarray(full[:, i]) for i in range(3))
    lo = np.minimum(lo, v)
    hi = np.maximum(hi, v)
    if steps:
        from ltlmdp.linalg import ROUNDING

        slack = ROUNDING * (steps + 1)
        inner = (v > 0.0) & (v < 1.0)
        lo[inner] = np.maximum(lo[inner] - slack, 0.0)
        hi[inner] = np.minimum(hi[inner] + slack, 1.0)
    return _frozen(v), _frozen(lo), _frozen(hi)


def _reward_distance(mdp: MDP, inside: np.ndarray, target: np.ndarray, rew: np.ndarray,
                     cap: int) -> np.ndarray:
    """The least reward accumulated along a path from each state through *inside* states
    to *target* (0 on *target*), exact up to *cap* (a larger one, or no path: the int64
    maximum): Dijkstra on the integer rewards, each edge weighted ``min(r, cap) * (n + 1)
    + 1`` (csgraph drops edges of weight 0; a path has at most ``n`` edges, so the least
    weight divided by ``n + 1`` is the least reward; every weight up to ``cap * (n + 1)``
    is an integer that a double holds exactly)."""
    n = mdp.n_states
    far = np.iinfo(np.int64).max
    out = np.full(n, far, dtype=np.int64)
    out[target] = 0
    src = mdp.transition_state
    keep = inside[src]
    if not keep.any() or not target.any():
        return out
    tsrc = src[keep].astype(np.int64)
    tdst = mdp.succ[keep].astype(np.int64)
    scale = n + 1
    if (cap + 1) * scale >= 2 ** 53:
        raise PropertyError(f"reward bound: {cap} levels on {n} states are beyond the exact "
                            "range of the shortest-path search")
    w = np.minimum(rew[mdp.transition_source[keep]], cap + 1).astype(np.float64) * scale + 1.0
    # reversed edges (successor -> state), the lightest of parallel edges
    key = tdst * n + tsrc
    order = np.lexsort((w, key))
    key, w = key[order], w[order]
    first = np.concatenate([[True], key[1:] != key[:-1]])
    key, w = key[first], w[first]
    g = sp.csr_array((w, (key // n, key % n)), shape=(n, n))
    dist = csgraph.dijkstra(g, directed=True, indices=np.flatnonzero(target), min_only=True)
    ok = np.isfinite(dist) & (dist < (cap + 1) * scale)
    out[ok] = dist[ok].astype(np.int64) // scale
    out[target] = 0
    return out
