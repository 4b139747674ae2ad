"""Long-run average reward (mean payoff) and steady-state probabilities, every state.

:func:`long_run_average` gives, at every state, the long-run average reward
``lim_{n -> inf} (1/n) E[sum_{i<n} reward of step i]`` of a Markov chain, or its
maximum (minimum) over the schedulers of an MDP, with bounds. The reward of a step
from state ``s`` by choice ``c`` is ``state_reward[s] + choice_reward[c]`` (PRISM and
Storm sum state and action rewards). Steady-state probabilities (PRISM's ``S=? [ phi
]`` on a Markov chain, Storm's ``LRAmax=? [ phi ]`` on an MDP) are the same function
with the indicator of ``phi`` as the state reward.

Two phases, as Storm's ``SparseNondeterministicInfiniteHorizonHelper``:

1. **The gain of each component** where runs stay forever: the bottom SCCs of a Markov
   chain, the maximal end components (:func:`checker.graph.mec_decomposition`) of an
   MDP.

   - *Markov chain.* For a bottom SCC ``B`` with a reference state ``z``, the expected
     reward ``R`` and number of steps ``T`` until the run (re)enters ``z`` are one sparse
     linear system ``(I - P) x = b`` on ``B \\ {z}`` (a nonsingular M-matrix: ``z`` is
     reached from every state), solved for ``b = r`` and ``b = 1``; the gain is
     ``R_z / T_z`` (the renewal-reward theorem). All bottom SCCs are one block-diagonal
     system, solved at once (:mod:`ltlmdp.linalg`).
   - *MDP.* Value iteration on all MECs at once, each restricted to its internal
     choices, made aperiodic by a self-loop of probability ``1 - TAU`` (which changes no
     gain): ``x' = opt_c (r_c + TAU P_c x) + (1 - TAU) x``. Then the greedy policy's
     gain is evaluated exactly as above, per MEC the best of its bottom SCCs: a gain
     some policy achieves (a MEC is strongly connected, so any of its bottom SCCs is
     reached with probability 1), the value reported.

   **Bounds.** For any vector ``x``, ``min_C (T x - x) <= g* <= max_C (T x - x)`` on a
   component ``C`` (the Bellman operator ``T``; Puterman, Theorem 8.5.5): for a Markov
   chain ``x`` is the relative value ``h = R - g T`` of the linear solve, for an MDP
   the last value-iteration iterate, whose span for the maximum gives the upper bound
   (and the evaluated policy's gain, certified the same way, the lower), for the
   minimum the reverse. Value iteration stops when the bounds of every MEC are within
   :data:`GAIN_TOLERANCE` (relative to the gain, absolute below 1), or after
   :data:`MAX_SWEEPS` sweeps (the bounds are then wider, still sound; logged). The
   bounds are sound up to the floating-point rounding of these residuals, which is
   added to them (:data:`ltlmdp.linalg.ROUNDING` per unit of the magnitudes involved).

2. **The expected gain reached**: the MDP with each component collapsed into one
   state whose choices are the choices of its states that leave it plus a *stay* choice
   ending the run with the component's gain (Storm's "stochastic shortest path"
   quotient, in which no end component is left). Written as a reachability problem
   (the stay choice reaches a goal with probability ``(g - g_min) / (g_max - g_min)``),
   it is solved by the reachability engine :func:`checker.reach.reachability` (maximum
   or minimum: every scheduler ends in some component, and on a component the best it
   can do is the component's gain), with its sound bounds, widened by how far the
   gains are from their bounds (the answer is 1-Lipschitz in the gains).

No Python loop runs over states or over components: the loops are over value-iteration
sweeps (with the MECs still not converged) and the engine's.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp

from ltlmdp import linalg
from ltlmdp.errors import InconsistencyError
from ltlmdp.mdp import MDP, index_dtype
from ltlmdp.util import concat_ranges

from checker._segments import SegmentReduce
from checker.graph import bottom_sccs, mec_decomposition
from checker.reach import reachability

__all__ = ["long_run_average", "component_gains", "TAU", "GAIN_TOLERANCE", "MAX_SWEEPS"]

log = logging.getLogger(__name__)

#: the probability of a step of the original model in value iteration (``1 - TAU``: the
#: self-loop that makes each MEC aperiodic)
TAU = 0.9
#: value iteration on a MEC stops when its gain bounds are this close (relative to the
#: gain, absolute below 1)
GAIN_TOLERANCE = 1e-12
#: value iteration first stops at this width, then the greedy policy is evaluated
FIRST_TOLERANCE = 1e-7
#: value-iteration sweeps at most
MAX_SWEEPS = 200_000
#: rows of a state whose values differ by less than this (relative) are ties for the greedy policy
TIE_TOLERANCE = 1e-12


def long_run_average(mdp: MDP, state_reward: np.ndarray | None, choice_reward: np.ndarray | None,
                     *, minimize: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The long-run average reward at every state (the maximum over schedulers, or with
    *minimize* the minimum; a Markov chain, ``mdp.kind == "dtmc"``, has one value):
    ``(values, lower, upper)``, float arrays over states (see the module docstring).

    Parameters
    ----------
    mdp : MDP
    state_reward : one finite value per state, or None (0)
    choice_reward : one finite value per choice, or None (0)
    minimize : the minimum over schedulers instead of the maximum

    Examples
    --------
    A two-state cycle earning 1 in one state, and an absorbing state earning 3 reached
    from it by a second choice:

    >>> from ltlmdp.mdp import MDPBuilder
    >>> b = MDPBuilder(); _ = b.add_states(3)
    >>> b.add_choice(0, "a", {1: 1.0}); b.add_choice(1, "a", {0: 1.0})
    >>> b.add_choice(1, "b", {2: 1.0}); b.add_choice(2, "a", {2: 1.0})
    >>> m = b.build()
    >>> v, lo, hi = long_run_average(m, np.array([1.0, 0.0, 3.0]), None)
    >>> v.tolist(), bool(np.all(lo <= v)) and bool(np.all(v <= hi))
    ([3.0, 3.0, 3.0], True)
    >>> long_run_average(m, np.array([1.0, 0.0, 3.0]), None, minimize=True)[0].tolist()
    [0.5, 0.5, 3.0]
    """
    r = _choice_rewards(mdp, state_reward, choice_reward)
    dtmc = mdp.kind == "dtmc" or mdp.n_choices == mdp.n_states
    minimize = bool(minimize) and not dtmc
    comp, internal, gain, g_lo, g_hi = component_gains(mdp, r, minimize=minimize)
    v, lo, hi = _expected_gain(mdp, comp, internal, gain, g_lo, g_hi, minimize, dtmc)
    if len(r):
        # every long-run average is a mean of choice rewards: the bounds' rounding never
        # takes them past the smallest or largest one (a zero reward's bounds are not
        # [-2e-13, 2e-13])
        least, most = float(r.min()), float(r.max())
        lo, hi = np.maximum(lo, least), np.minimum(hi, most)
        v = np.clip(v, lo, hi)
    return v, lo, hi


def _choice_rewards(mdp: MDP, state_reward, choice_reward) -> np.ndarray:
    r = np.zeros(mdp.n_choices)
    for what, arr, size, spread in (("state_reward", state_reward, mdp.n_states, True),
                                    ("choice_reward", choice_reward, mdp.n_choices, False)):
        if arr is None:
            continue
        a = np.asarray(arr, dtype=np.float64)
        if a.shape != (size,):
            raise ValueError(f"{what} has shape {a.shape}, expected ({size},)")
        if not np.all(np.isfinite(a)):
            bad = int(np.flatnonzero(~np.isfinite(a))[0])
            raise ValueError(f"{what}[{bad}] is {a[bad]!r}, expected a finite number")
        r += a[mdp.choice_state] if spread else a
    return r


# ------------------------------------------------------------------ phase 1: gains
def component_gains(mdp: MDP, r: np.ndarray, *, minimize: bool = False
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The components where runs stay (bottom SCCs of a Markov chain, MECs of an MDP)
    and the optimal gain of each, for the per-choice rewards *r*.

    Returns ``(comp, internal, gain, lower, upper)``: the component of each state (-1:
    none), the mask of the choices that stay inside their component, and per
    component its gain with sound bounds.
    """
    dtmc = mdp.kind == "dtmc" or mdp.n_choices == mdp.n_states
    if dtmc:
        chain = mdp.matrix if mdp.n_choices == mdp.n_states else None
        n_c, labels, is_bottom = bottom_sccs(chain)
        bid = np.cumsum(is_bottom) - 1
        comp = np.where(is_bottom[labels], bid[labels], -1).astype(np.int64)
        internal = comp[mdp.choice_state] >= 0
        states = np.flatnonzero(comp >= 0)
        K = int(is_bottom.sum())
        if not K:
            e = np.zeros(0)
            return comp, internal, e, e, e
        sub = chain[states][:, states]
        lab, g, lo, hi = _bscc_gains(sub, r[states], comp[states])
        return comp, internal, g, lo, hi
    mec = mec_decomposition(mdp)
    comp = mec.mec_of_state.astype(np.int64)
    g, lo, hi = _mec_gains(mdp, r, comp, mec.n_mecs, np.asarray(mec.choices), minimize)
    return comp, np.asarray(mec.choices), g, lo, hi


def _bscc_gains(chain: sp.csr_array, r: np.ndarray, label: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gains of the bottom SCCs of the closed chain *chain* (rows: states, each row a
    distribution over the same states) with state rewards *r*.

    *label* numbers the bottom SCCs of the states when the caller knows them (every state
    in one; -1 for a transient state), else they are found here. Returns
    ``(label, gain, lower, upper)`` per bottom SCC.
    """
    chain = sp.csr_array(chain)
    k = chain.shape[0]
    if label is None:
        n_c, labels, is_bottom = bottom_sccs(chain)
        bid = np.cumsum(is_bottom) - 1
        label = np.where(is_bottom[labels], bid[labels], -1).astype(np.int64)
    K = int(label.max()) + 1 if k and label.max() >= 0 else 0
    if not K:
        e = np.zeros(0)
        return label, e, e, e
    member = np.flatnonzero(label >= 0)
    ref = np.full(K, k, dtype=np.int64)
    np.minimum.at(ref, label[member], member)        # the first state of each
    is_ref = np.zeros(k, dtype=bool)
    is_ref[ref] = True
    rest = np.flatnonzero((label >= 0) & ~is_ref)
    # expected reward R and steps T from each non-reference state until the reference
    RT = np.zeros((k, 2))
    if len(rest):
        p = chain[rest][:, rest]
        a = sp.identity(len(rest), format="csr") - p
        for col, b in ((0, r[rest]), (1, np.ones(len(rest)))):
            x, _how = linalg.solve(a, b)
            RT[rest, col] = x
    # ... and around the cycle from the reference state
    rows = chain[ref]
    around = rows @ np.where(is_ref[:, None], 0.0, RT)
    R = r[ref] + around[:, 0]
    T = 1.0 + around[:, 1]
    g = R / T
    # relative values h = R - g T (0 at each reference state), and the span certificate
    h = np.zeros(k)
    h[rest] = RT[rest, 0] - g[label[rest]] * RT[rest, 1]
    ph = chain @ h
    d = r + ph - h
    slack = linalg.ROUNDING * (np.abs(r) + abs(chain) @ np.abs(h) + np.abs(h))
    lo = np.full(K, np.inf)
    hi = np.full(K, -np.inf)
    np.minimum.at(lo, label[member], (d - slack)[member])
    np.maximum.at(hi, label[member], (d + slack)[member])
    g = np.clip(g, lo, hi)
    return label, g, lo, hi


def _tolerance(lo: np.ndarray, hi: np.ndarray, tol: float) -> np.ndarray:
    """*tol* relative to the gain, absolute below 1."""
    return tol * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))


class _MecSystem:
    """The MECs of an MDP with their internal choices, over local states grouped by MEC:
    ``P`` (rows: internal choices grouped by state, columns: local states), the rewards
    ``rc`` of the rows, ``n_ch`` rows per state, ``mec_of`` each local state's MEC."""

    def __init__(self, mdp: MDP, r: np.ndarray, comp: np.ndarray, K: int, internal: np.ndarray):
        states = np.flatnonzero(comp >= 0)
        states = states[np.argsort(comp[states], kind="stable")]     # grouped by MEC
        k = len(states)
        loc = np.full(mdp.n_states, -1, dtype=np.int64)
        loc[states] = np.arange(k)
        cs = mdp.choice_state
        ch = np.flatnonzero(internal)
        ch = ch[np.argsort(loc[cs[ch]], kind="stable")]              # grouped by local state
        self.n_ch = np.bincount(loc[cs[ch]], minlength=k)
        lens = (mdp.indptr[ch + 1] - mdp.indptr[ch]).astype(np.int64)
        tr = concat_ranges(mdp.indptr[ch], lens)
        self.P = sp.csr_array((mdp.prob[tr], loc[mdp.succ[tr]],
                               np.concatenate([[0], np.cumsum(lens)])), shape=(len(ch), k))
        self.rc = r[ch]
        self.mec_of = comp[states]
        self.K = K
        self.k = k


def _mec_gains(mdp: MDP, r: np.ndarray, comp: np.ndarray, K: int, internal: np.ndarray,
               minimize: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The optimal gain of each MEC with sound bounds: value iteration to
    :data:`FIRST_TOLERANCE`, the greedy policy's exact gain, and value iteration on, a
    thousand times tighter each round, on the MECs whose bounds are still wider than
    :data:`GAIN_TOLERANCE` (see the module docstring)."""
    if not K:
        e = np.zeros(0)
        return e, e, e
    sysm = _MecSystem(mdp, r, comp, K, internal)
    vi = _ValueIteration(sysm, minimize)
    active = np.ones(K, dtype=bool)
    tol = FIRST_TOLERANCE
    val = np.zeros(K)
    p_lo = np.full(K, -np.inf)
    p_hi = np.full(K, np.inf)
    pick = np.full(sysm.k, -1, dtype=np.int64)
    while True:
        vi.run(active, tol)
        # the greedy policy's gain, per MEC the best bottom SCC of its chain (again only
        # for the MECs still active whose greedy choices have changed)
        new = vi.greedy()
        redo = np.zeros(K, dtype=bool)
        redo[sysm.mec_of[new != pick]] = True
        redo &= active
        if redo.any():
            pick = np.where(redo[sysm.mec_of], new, pick)
            v, lo, hi = _policy_gains(sysm, pick, minimize, redo)
            val[redo], p_lo[redo], p_hi[redo] = v[redo], lo[redo], hi[redo]
        lo_b = np.maximum(vi.lo, p_lo) if not minimize else vi.lo.copy()
        hi_b = np.minimum(vi.hi, p_hi) if minimize else vi.hi.copy()
        if np.any(lo_b > hi_b):
            bad = int(np.flatnonzero(lo_b > hi_b)[0])
            raise InconsistencyError(
                f"the gain bounds of end component {bad} cross: value iteration and the greedy "
                f"policy's gain give [{lo_b[bad]!r}, {hi_b[bad]!r}]")
        active = (hi_b - lo_b) > _tolerance(lo_b, hi_b, GAIN_TOLERANCE)
        if not active.any() or tol <= GAIN_TOLERANCE or vi.sweeps >= MAX_SWEEPS:
            break
        tol = max(tol * 1e-3, GAIN_TOLERANCE)
    if active.any():
        log.warning("long-run average: %d end component(s) with gain bounds wider than %g "
                    "after %d value-iteration sweeps (widest %.3g)", int(active.sum()),
                    GAIN_TOLERANCE, vi.sweeps, float((hi_b - lo_b).max()))
    return np.clip(val, lo_b, hi_b), lo_b, hi_b


def _policy_gains(sysm: _MecSystem, pick: np.ndarray, minimize: bool, which: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per MEC of *which*: the best (smallest with *minimize*) gain of a bottom SCC of the
    chain of the rows *pick* (one per local state), and the certified bounds of that gain
    (the other MECs get 0 and infinite bounds)."""
    K = sysm.K
    st = np.flatnonzero(which[sysm.mec_of])         # (their MECs are closed under the rows)
    rows = pick[st]
    label, bg, b_lo, b_hi = _bscc_gains(sysm.P[rows][:, st], sysm.rc[rows])
    member = label >= 0
    b_mec = np.zeros(len(bg), dtype=np.int64)
    b_mec[label[member]] = sysm.mec_of[st][member]
    # the best bottom SCC of each MEC, by its gain (ties: the first)
    key = -bg if not minimize else bg
    order = np.lexsort((key, b_mec))
    first = order[np.concatenate([[True], b_mec[order][1:] != b_mec[order][:-1]])]
    val = np.zeros(K)
    lo = np.full(K, -np.inf)
    hi = np.full(K, np.inf)
    val[b_mec[first]] = bg[first]
    lo[b_mec[first]] = b_lo[first]
    hi[b_mec[first]] = b_hi[first]
    return val, lo, hi


class _ValueIteration:
    """Value iteration of the aperiodic MECs of *sysm*, all at once; :meth:`run` iterates
    the active MECs until their bounds are within a tolerance, keeping the iterate, the
    row values and the bounds between runs."""

    def __init__(self, sysm: _MecSystem, minimize: bool) -> None:
        self.s = sysm
        self.minimize = minimize
        K = sysm.K
        self.lo = np.full(K, -np.inf)
        self.hi = np.full(K, np.inf)
        self.x = np.zeros(sysm.k)
        self.q = sysm.rc.copy()
        self.sweeps = 0

    def greedy(self) -> np.ndarray:
        """Per local state the first row optimal for the last iterate (within
        :data:`TIE_TOLERANCE` relative: rows equal up to rounding are ties, so that the
        choice does not flip from one iterate to the next)."""
        s = self.s
        starts = np.concatenate([[0], np.cumsum(s.n_ch)[:-1]])
        grp = np.repeat(np.arange(s.k), s.n_ch)
        op = np.minimum if self.minimize else np.maximum
        best = op.reduceat(self.q, starts)[grp]
        tie = TIE_TOLERANCE * np.maximum(1.0, np.abs(best))
        ok = self.q <= best + tie if self.minimize else self.q >= best - tie
        at_best = np.flatnonzero(ok)
        return at_best[np.searchsorted(at_best, starts)]

    def run(self, active: np.ndarray, tol: float) -> None:
        """Iterate until the MECs of *active* have bounds within *tol* (relative, absolute
        below 1). The iteration runs on a sub-system of the MECs not yet converged, made
        again when they hold less than half of its states."""
        s = self.s
        active = active.copy()
        while active.any() and self.sweeps < MAX_SWEEPS:
            act_mec = np.flatnonzero(active)
            keep = active[s.mec_of]
            st = np.flatnonzero(keep)
            chs = np.flatnonzero(np.repeat(keep, s.n_ch))
            Pa = s.P[chs][:, st]
            ra = s.rc[chs]
            best = SegmentReduce(s.n_ch[st], minimize=self.minimize)
            sizes = np.bincount(s.mec_of[st], minlength=s.K)[act_mec]
            ms = np.concatenate([[0], np.cumsum(sizes)[:-1]])
            r_abs = np.maximum.reduceat(np.abs(ra), np.concatenate(
                [[0], np.cumsum(s.n_ch[st])[:-1]]))
            xa = self.x[st]
            left = np.ones(len(act_mec), dtype=bool)      # not converged, of act_mec
            while self.sweeps < MAX_SWEEPS:
                for _ in range(10):
                    q = ra + TAU * (Pa @ xa)
                    y = best(q) + (1.0 - TAU) * xa
                    d = y - xa
                    xa = y - np.repeat(np.minimum.reduceat(y, ms), sizes)
                self.sweeps += 10
                # the span of T x - x bounds the gain; the rounding of y and d is added
                slack = linalg.ROUNDING * np.maximum.reduceat(np.abs(y) + np.abs(y - d) + r_abs, ms)
                lo = np.minimum.reduceat(d, ms) - slack
                hi = np.maximum.reduceat(d, ms) + slack
                self.lo[act_mec] = np.maximum(self.lo[act_mec], lo)
                self.hi[act_mec] = np.minimum(self.hi[act_mec], hi)
                left &= (self.hi[act_mec] - self.lo[act_mec]) > _tolerance(
                    self.lo[act_mec], self.hi[act_mec], tol)
                if not left.any() or sizes[left].sum() < len(st) / 2:
                    break
            self.x[st] = xa
            self.q[chs] = q
            active[act_mec[~left]] = False


# ------------------------------------------------------------------ phase 2: reaching them
def _expected_gain(mdp: MDP, comp: np.ndarray, internal: np.ndarray, gain: np.ndarray,
                   g_lo: np.ndarray, g_hi: np.ndarray, minimize: bool, dtmc: bool
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The optimal expected gain of the component a run ends in, at every state, on the
    quotient of the components (see the module docstring)."""
    n = mdp.n_states
    K = len(gain)
    if K == 0:
        raise InconsistencyError("a finite model with no bottom SCC / end component")
    gmin, gmax = float(gain.min()), float(gain.max())
    below = float(np.max(gain - g_lo))
    above = float(np.max(g_hi - gain))
    if gmax == gmin:     # every run ends in a component of the same gain
        v = np.full(n, gmin)
        return _frozen(v), _frozen(v - below), _frozen(v + above)
    span = gmax - gmin
    trans = comp < 0
    m = int(trans.sum())
    qid = np.where(trans, np.cumsum(trans) - 1, m + comp).astype(np.int64)
    goal, sink = m + K, m + K + 1
    cs = mdp.choice_state
    kept = ~internal          # (a transient state's choices, a component's leaving choices)
    ch = np.flatnonzero(kept)
    owner = qid[cs[ch]]
    # rows: the kept choices grouped by quotient state, then (per component) its stay row
    key = np.concatenate([owner * 2, (m + np.arange(K)) * 2 + 1, [goal * 2, sink * 2]])
    order = np.argsort(key, kind="stable")
    n_rows = len(key)
    lens = (mdp.indptr[ch + 1] - mdp.indptr[ch]).astype(np.int64)
    tr = concat_ranges(mdp.indptr[ch], lens)
    t = np.repeat(np.arange(len(ch)), lens)
    p = (gain - gmin) / span
    p_stay = np.stack([p, 1.0 - p], axis=1)
    stay_succ = np.stack([np.full(K, goal), np.full(K, sink)], axis=1)
    ok = p_stay > 0.0
    k_ch = len(ch)
    rows = np.concatenate([t, np.repeat(k_ch + np.arange(K), 2)[ok.ravel()],
                           [k_ch + K, k_ch + K + 1]])
    cols = np.concatenate([qid[mdp.succ[tr]], stay_succ.ravel()[ok.ravel()], [goal, sink]])
    vals = np.concatenate([mdp.prob[tr], p_stay.ravel()[ok.ravel()], [1.0, 1.0]])
    inv = np.empty(n_rows, dtype=np.int64)
    inv[order] = np.arange(n_rows)
    mat = sp.csr_array((vals, (inv[rows], cols)), shape=(n_rows, m + K + 2))   # (summed)
    mat.sort_indices()
    n_q = m + K + 2
    row_of_state = np.bincount(np.concatenate([owner, m + np.arange(K), [goal, sink]]),
                               minlength=n_q)
    row_starts = np.concatenate([[0], np.cumsum(row_of_state)])
    quotient = MDP.from_trusted_arrays(
        row_starts.astype(index_dtype(n_rows)), mat.indptr.astype(index_dtype(mat.nnz)),
        mat.indices.astype(index_dtype(n_q)), mat.data, np.zeros(n_rows, dtype=np.int32),
        ("a",), kind="dtmc" if dtmc else "mdp")
    target = np.zeros(n_q, dtype=bool)
    target[goal] = True
    res = reachability(quotient, target, minimize=minimize)
    pv, pl, ph = (np.asarray(a)[qid] for a in (res.values, res.lower, res.upper))
    rnd = linalg.ROUNDING * (abs(gmin) + span)
    v = gmin + span * pv
    lo = gmin + span * pl - below - rnd
    hi = gmin + span * ph + above + rnd
    return _frozen(v), _frozen(np.minimum(lo, v)), _frozen(np.maximum(hi, v))


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a
