"""Verify a policy: induced Markov chain, its BSCCs, the satisfaction probability, a certificate.

A stationary policy on the product induces a Markov chain. With probability 1
a run ends in a bottom SCC (BSCC) and visits each of its states infinitely
often, so a BSCC is *accepting* iff for some pair it avoids ``Fin`` and meets
every ``Inf`` mask. The satisfaction probability is the probability of
reaching an accepting BSCC: one sparse linear solve on the transient states
that can reach one. Probability one (no rejecting BSCC reachable) and zero (no
accepting BSCC reachable) are decided on the graph.

A policy of the MDP (memoryless, or a finite-memory controller) is verified on
the product of the model with the automaton and the controller's memory: the
memory and the automaton state both update on the label of the entered state.

:func:`recheck_certificate` re-derives the facts a :class:`Certificate` states
from the model, the automaton and the policy alone, with its own (plain scipy)
graph code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ltlmdp import linalg
from ltlmdp.automata.rabin import RabinAutomaton
from ltlmdp.errors import InconsistencyError, PolicyError
from ltlmdp.mdp import MDP
from ltlmdp.product import Product, build_product

from checker.graph import bottom_sccs
from checker.policies.kinds import (
    FiniteMemoryController,
    MemorylessPolicy,
    ProductController,
    check_product_policy,
    describe,
    resolve,
)

__all__ = [
    "BSCCRecord",
    "Certificate",
    "Verification",
    "induced_chain",
    "verify_policy",
    "InducedChain",
    "induced_model",
    "ModelReward",
    "ProductReturn",
    "RewardResult",
    "policy_reward",
    "recheck_certificate",
    "require_recheck",
    "require_within_pmax",
    "PROBABILITY_TOLERANCE",
]

#: certificates re-check their probability within this absolute tolerance
PROBABILITY_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class BSCCRecord:
    """One reachable BSCC of the induced chain.

    Attributes
    ----------
    states : ndarray of int64, shape (k, 2) or (k, 3)
        Its states as (MDP state, automaton state[, memory state]) rows, sorted.
    accepting : bool
    pair : int or None
        The witness pair of an accepting BSCC (avoids its Fin, meets each Inf mask).
    reason : str
        Why it accepts or rejects, one clause per pair.
    """

    states: np.ndarray
    accepting: bool
    pair: int | None
    reason: str

    def to_json(self) -> dict:
        return {"states": self.states.tolist(), "accepting": self.accepting,
                "pair": self.pair, "reason": self.reason}


@dataclass(frozen=True, eq=False)
class Certificate:
    """What :func:`verify_policy` found, in a form :func:`recheck_certificate` can check."""

    probability: float
    probability_one: bool
    probability_zero: bool
    bsccs: tuple[BSCCRecord, ...]
    reachable_states: int

    def to_json(self) -> dict:
        return {"probability": self.probability, "probability_one": self.probability_one,
                "probability_zero": self.probability_zero,
                "reachable_states": self.reachable_states,
                "bsccs": [b.to_json() for b in self.bsccs]}


@dataclass(frozen=True, eq=False)
class Verification:
    """The result of :func:`verify_policy`.

    Attributes
    ----------
    probability : float
        Satisfaction probability from the initial state (exactly 1.0 / 0.0 when
        the graph decides it).
    probability_one, probability_zero : bool
        Decided by graph analysis.
    certificate : Certificate
    values : ndarray of float
        Satisfaction probability from every state of ``product`` (for an MDP
        policy, the product with the controller's memory).
        For a :class:`~checker.policies.kinds.ProductController`, over (product
        state, memory) pairs ``p * n_memory + m``.
    product : Product
        The product the chain lives on.
    policy : ndarray of int64 or None
        The policy as a product policy of ``product``; None for a stochastic
        policy (see *distribution*) and a product controller.
    kind : str
        What was verified: ``"product"``, ``"memoryless"``, ``"controller"``,
        ``"product-controller"``, or a kind of :mod:`checker.policies.kinds`
        (``"actions"``, ``"probabilities"``, ``"q-greedy"``, ``"q-softmax"``,
        ``"callable"``).
    details : dict
        JSON facts about the policy: ``kind``, and for a greedy Q-table ``ties``
        (``states`` with a tied maximum, how many of them the chain reaches,
        the ``first`` such (s, q), reached if any) and for softmax ``temperature``.
    distribution : scipy.sparse.csr_array or None
        For a stochastic policy: its probability of each choice of ``product.mdp``
        in each product state (shape (n_states, n_choices)).
    reward : RewardResult or None
        With ``reward=``: the policy's expected reward (:func:`policy_reward`).
    """

    probability: float
    probability_one: bool
    probability_zero: bool
    certificate: Certificate
    values: np.ndarray
    product: Product
    policy: np.ndarray | None
    kind: str = "product"
    details: dict = field(default_factory=dict)
    distribution: sp.csr_array | None = None
    reward: "RewardResult | None" = None


def _with_memory(automaton: RabinAutomaton, ctl: FiniteMemoryController) -> RabinAutomaton:
    """The automaton × controller memory, both reading the entered state's label."""
    aps = list(automaton.aps) + [a for a in ctl.aps if a not in automaton.aps]
    na = len(automaton.aps)
    nm = ctl.n_memory
    letters = np.arange(2 ** len(aps), dtype=np.int64)
    la = letters & ((1 << na) - 1)
    lc = np.zeros_like(letters)
    for j, a in enumerate(ctl.aps):
        lc |= ((letters >> aps.index(a)) & 1) << j
    dq = np.asarray(automaton.delta, dtype=np.int64)[:, la]  # (nq, L)
    dm = ctl.update[:, lc]  # (nm, L)
    delta = (dq[:, None, :] * nm + dm[None, :, :]).reshape(automaton.n_states * nm, len(letters))
    qi = np.repeat(np.arange(automaton.n_states), nm)
    pairs = [(p.fin[qi], [m[qi] for m in p.inf]) for p in automaton.pairs]
    return RabinAutomaton.from_table(aps, delta, automaton.initial * nm + ctl.initial, pairs)


def _as_product_policy(product: Product, policy: Any) -> tuple[Product, np.ndarray, int]:
    """(product the chain lives on, product policy, memory size or 0) of a deterministic
    policy on a product: a product policy array, a memoryless policy or a controller."""
    model = product.model
    if isinstance(policy, MemorylessPolicy):
        ch = np.asarray(policy.choice, dtype=np.int64)
        if ch.shape != (model.n_states,):
            raise PolicyError(f"a memoryless policy needs one choice per MDP state "
                              f"({model.n_states}), got shape {ch.shape}")
        local = ch[product.state_mdp] - model.row_starts[product.state_mdp]
        pol = product.mdp.row_starts[:-1] + local
        return product, check_product_policy(product, pol), 0
    if isinstance(policy, FiniteMemoryController):
        comb = _with_memory(product.automaton, policy)
        prod2 = build_product(model, comb)
        nm = policy.n_memory
        s = prod2.state_mdp
        m = prod2.state_aut % nm
        c = policy.choice[s, m]
        bad = np.flatnonzero(c < 0)
        if len(bad):
            b = int(bad[0])
            raise PolicyError(f"the controller gives no action for MDP state {int(s[b])} "
                              f"in memory state {int(m[b])}, which the controlled run can reach")
        pol = prod2.mdp.row_starts[:-1] + (c - model.row_starts[s])
        return prod2, check_product_policy(prod2, pol), nm
    return product, check_product_policy(product, policy), 0


@dataclass(frozen=True, eq=False)
class _Space:
    """The states of an induced chain and their acceptance.

    Either a product (a controller's memory folded into its automaton state,
    *nm* memory states, 0 for none), or, for a product controller, product
    states x *pm* memory states (chain state ``p * pm + m``).
    """

    product: Product
    n: int
    initial: int
    pairs: tuple[tuple[np.ndarray, tuple[np.ndarray, ...]], ...]
    nm: int = 0
    pm: int = 0

    @property
    def width(self) -> int:
        return 3 if (self.nm or self.pm) else 2

    def rows(self, ids: np.ndarray) -> np.ndarray:
        """(s, q[, m]) rows of chain states *ids*, sorted."""
        if self.pm:
            p, m = ids // self.pm, ids % self.pm
            rows = np.stack([self.product.state_mdp[p], self.product.state_aut[p], m], axis=1)
            return rows[np.lexsort(rows.T[::-1])]
        return _state_rows(self.product, ids, self.nm)

    def ids(self, rows: np.ndarray) -> np.ndarray:
        """Chain states of (s, q[, m]) rows; -1 where a row is no state."""
        nm, pm = self.nm, self.pm
        if pm:
            p = np.atleast_1d(self.product.index(rows[:, 0], rows[:, 1]))
            ok = (p >= 0) & (rows[:, 2] >= 0) & (rows[:, 2] < pm)
            return np.where(ok, p * pm + rows[:, 2], -1)
        q = rows[:, 1] * nm + rows[:, 2] if nm else rows[:, 1]
        if nm:
            ok = (rows[:, 2] >= 0) & (rows[:, 2] < nm)
            return np.where(ok, np.atleast_1d(self.product.index(rows[:, 0], q)), -1)
        return np.atleast_1d(self.product.index(rows[:, 0], q))


def _product_space(prod: Product, nm: int) -> _Space:
    return _Space(prod, prod.n_states, prod.initial,
                  tuple((p.fin, tuple(p.inf)) for p in prod.pairs), nm=nm)


def _stochastic_chain(mdp: MDP, weights: sp.csr_array) -> sp.csr_array:
    """``weights @ mdp.matrix`` with the graph of its support: an entry whose product of a
    positive probability and a positive transition underflows to 0 is kept (as the smallest
    positive float), so BSCCs are decided on the support, never on a rounding."""
    mat = _positive(mdp.matrix)
    chain = _positive(weights @ mat)
    support = sp.csr_array(weights.astype(bool).astype(np.int32) @ mat.astype(bool).astype(np.int32))
    if support.nnz != chain.nnz:
        tiny = np.nextafter(0.0, 1.0)
        chain = _positive(chain + support.astype(np.float64) * tiny)
    chain.sort_indices()
    return chain


def _controller_chain(product: Product, ctl: Any) -> tuple[_Space, sp.csr_array, np.ndarray]:
    """The chain of a :class:`~checker.policies.kinds.ProductController` over p * n_memory + m,
    and the product choice row taken in each of its states (0 at pairs without an action,
    which the run does not reach)."""
    n_p = product.n_states
    update = np.asarray(ctl.update)
    choice = np.asarray(ctl.choice)
    for name, arr in (("update", update), ("choice", choice)):
        if arr.ndim != 2 or arr.shape[0] != n_p or arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer):
            raise PolicyError(f"the product controller's {name} table is a {arr.dtype} array of shape "
                              f"{arr.shape}; expected integers of shape ({n_p}, n_memory)")
    if update.shape != choice.shape or update.shape[1] < 1:
        raise PolicyError(f"the product controller's update {update.shape} and choice {choice.shape} "
                          "tables differ in shape (expected both (n_product, n_memory), n_memory >= 1)")
    pm = update.shape[1]
    update = update.astype(np.int64)
    choice = choice.astype(np.int64)
    m0 = int(ctl.initial)
    if not 0 <= m0 < pm or update.min() < 0 or update.max() >= pm:
        raise PolicyError(f"the product controller names a memory state out of range 0..{pm - 1}")
    k_p = np.diff(product.mdp.row_starts)
    bad = np.flatnonzero(((choice < -1) | (choice >= k_p[:, None])).any(axis=1))
    if len(bad):
        p = int(bad[0])
        raise PolicyError(f"the product controller gives state ({int(product.state_mdp[p])}, "
                          f"{int(product.state_aut[p])}) an action out of range 0..{int(k_p[p]) - 1}")
    n = n_p * pm
    local = np.maximum(choice, 0).reshape(n)  # undefined pairs act 0 until reached (an error then)
    rows = product.mdp.row_starts[np.repeat(np.arange(n_p), pm)] + local
    mat = _positive(product.mdp.matrix[rows])
    m_row = np.tile(np.arange(pm), n_p)
    m_of = np.repeat(m_row, np.diff(mat.indptr))
    cols = mat.indices.astype(np.int64) * pm + update[mat.indices, m_of]
    chain = sp.csr_array((mat.data, cols, mat.indptr), shape=(n, n))
    chain.sum_duplicates()
    chain.sort_indices()
    s0 = int(product.initial) * pm + int(update[product.initial, m0])
    order = csgraph.breadth_first_order(chain, s0, directed=True, return_predecessors=False)
    undefined = order[choice.reshape(n)[order] < 0]
    if len(undefined):
        i = int(undefined[0])
        p, m = i // pm, i % pm
        raise PolicyError(f"the product controller gives no action for state ({int(product.state_mdp[p])}, "
                          f"{int(product.state_aut[p])}) in memory state {m}, which the controlled run "
                          "can reach")
    pairs = tuple((np.repeat(p.fin, pm), tuple(np.repeat(x, pm) for x in p.inf)) for p in product.pairs)
    return _Space(product, n, s0, pairs, pm=pm), chain, rows


def _chain_of(product: Product, policy: Any) -> tuple[_Space, sp.csr_array, dict]:
    """(state space, induced chain, facts) of any policy kind on *product*.

    The facts: ``kind``, ``policy`` (a product policy of ``space.product`` or
    None), ``distribution`` (stochastic policies), ``resolved``
    (:class:`~checker.policies.kinds.Resolved` for the kinds of
    :mod:`checker.policies.kinds`), ``rows`` (the choice row of ``space.product.mdp``
    taken in each chain state; None for a stochastic policy).
    """
    if isinstance(policy, ProductController):
        space, chain, rows = _controller_chain(product, policy)
        return space, chain, {"kind": "product-controller", "policy": None, "rows": rows}
    if isinstance(policy, (MemorylessPolicy, FiniteMemoryController)):
        prod, pol, nm = _as_product_policy(product, policy)
        kind = "memoryless" if isinstance(policy, MemorylessPolicy) else "controller"
        return _product_space(prod, nm), induced_chain(prod, pol), {"kind": kind, "policy": pol,
                                                                   "rows": pol}
    res = resolve(product, policy)
    if res is None:
        pol = check_product_policy(product, policy)
        return _product_space(product, 0), induced_chain(product, pol), {
            "kind": "product", "policy": pol, "rows": pol}
    space = _product_space(product, 0)
    if res.choice is not None:
        pol = check_product_policy(product, res.choice)
        return space, induced_chain(product, pol), {"kind": res.kind, "policy": pol,
                                                    "resolved": res, "rows": pol}
    return space, _stochastic_chain(product.mdp, res.weights), {
        "kind": res.kind, "policy": None, "distribution": res.weights, "resolved": res,
        "rows": None}


def induced_chain(product: Product, policy: np.ndarray) -> sp.csr_array:
    """The (n_states, n_states) transition matrix of the chain a product policy induces.

    Only entries of positive probability are stored (a model's rows have no
    zeros; this holds the invariant for any product handed in), so the matrix
    is also the chain's graph.
    """
    return _positive(product.mdp.matrix[np.asarray(policy, dtype=np.int64)])


def _positive(m: Any) -> sp.csr_array:
    """*m* as CSR without its stored zeros (plain scipy; shared by verify and recheck)."""
    out = sp.csr_array(m)
    if out.nnz and not np.all(out.data > 0):
        out = out.copy()
        out.eliminate_zeros()
    return out


def _state_rows(product: Product, ids: np.ndarray, nm: int) -> np.ndarray:
    s = product.state_mdp[ids]
    q = product.state_aut[ids]
    if nm:
        rows = np.stack([s, q // nm, q % nm], axis=1)
    else:
        rows = np.stack([s, q], axis=1)
    order = np.lexsort(rows.T[::-1])
    return rows[order]


def verify_policy(product: Product, policy: Any, *, reward: Any = None) -> Verification:
    """Exact verification of a policy on *product*.

    Parameters
    ----------
    product : Product
    policy :
        A product policy array (a global choice row of ``product.mdp`` per
        product state), :class:`MemorylessPolicy`, :class:`FiniteMemoryController`,
        or a kind of :mod:`checker.policies.kinds`: :class:`~checker.policies.kinds.LocalActions`
        (or a 2-D integer array over (MDP state, automaton state) pairs),
        :class:`~checker.policies.kinds.StochasticPolicy`, :class:`~checker.policies.kinds.QTable`,
        :class:`~checker.policies.kinds.ProductController`, or a callable
        ``policy(mdp_state, automaton_state)`` returning a local action, an
        action name or a distribution over the state's actions (called once per
        product state).

    A stochastic policy induces the chain that mixes its actions' rows by their
    probabilities; its BSCCs are found on the graph of the support (every
    action of positive probability), so probability 0 / 1 stay graph facts.

    With *reward* (a :class:`ModelReward` or a :class:`ProductReturn`) the policy's
    expected reward on the same chain is evaluated too (:func:`policy_reward`) and
    returned as ``Verification.reward``.

    Returns
    -------
    Verification
    """
    space, chain, facts = _chain_of(product, policy)
    prod = space.product
    n = space.n
    n_comp, labels, is_bottom = bottom_sccs(chain)
    # reachable states from the initial state
    order = csgraph.breadth_first_order(chain, space.initial, directed=True, return_predecessors=False)
    reach = np.zeros(n, dtype=bool)
    reach[order] = True
    in_bottom = is_bottom[labels]
    # per BSCC and pair: meets Fin?  meets each Inf?
    n_pairs = len(space.pairs)
    acc_comp = np.zeros(n_comp, dtype=bool)
    witness = np.full(n_comp, -1, dtype=np.int64)
    meets_fin = np.zeros((n_pairs, n_comp), dtype=bool)
    misses_inf = np.full((n_pairs, n_comp), -1, dtype=np.int64)
    for i, (fin, inf) in enumerate(space.pairs):
        meets_fin[i, labels[in_bottom & fin]] = True
        ok = ~meets_fin[i]
        for j in range(len(inf) - 1, -1, -1):
            hit = np.zeros(n_comp, dtype=bool)
            hit[labels[in_bottom & inf[j]]] = True
            misses_inf[i, ~hit] = j
        ok &= misses_inf[i] < 0
        new = ok & ~acc_comp
        witness[new] = i
        acc_comp |= ok
    acc_comp &= is_bottom
    acc_states = in_bottom & acc_comp[labels]
    rej_states = in_bottom & ~acc_comp[labels]
    s0 = space.initial
    # graph facts
    can_acc = _reach_back(chain, acc_states)
    can_rej = _reach_back(chain, rej_states)
    prob_one = not can_rej[s0]
    prob_zero = not can_acc[s0]
    values = np.zeros(n)
    values[acc_states] = 1.0
    trans = can_acc & ~in_bottom
    if trans.any():
        ts = np.flatnonzero(trans)
        p_t = chain[ts]
        b = p_t @ acc_states.astype(np.float64)
        x, _delta = linalg.solve_absorbing(p_t[:, ts], b)
        values[ts] = np.clip(x, 0.0, 1.0)
    values[~can_acc] = 0.0
    values[~can_rej & can_acc] = 1.0
    values.setflags(write=False)
    prob = 1.0 if prob_one else 0.0 if prob_zero else float(values[s0])
    # certificate: the reachable BSCCs
    comps = np.unique(labels[reach & in_bottom])
    records = []
    members_order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[members_order], np.arange(n_comp + 1))
    for k in comps.tolist():
        ids = members_order[bounds[k]:bounds[k + 1]]
        rows = space.rows(ids)
        if acc_comp[k]:
            i = int(witness[k])
            reason = f"pair {i}: avoids Fin and meets every Inf set"
            records.append(BSCCRecord(rows, True, i, reason))
        else:
            why = []
            for i in range(n_pairs):
                if meets_fin[i, k]:
                    why.append(f"pair {i}: meets Fin")
                else:
                    why.append(f"pair {i}: misses Inf set {int(misses_inf[i, k])}")
            records.append(BSCCRecord(rows, False, None, "; ".join(why) or "no pair"))
    cert = Certificate(prob, prob_one, prob_zero, tuple(records), int(reach.sum()))
    details: dict = {"kind": facts["kind"]}
    if "resolved" in facts:
        details = describe(facts["resolved"], reach, prod)
    rew = None
    if reward is not None:
        rew = _evaluate(_induced(space, chain, facts), reward)
    return Verification(prob, prob_one, prob_zero, cert, values, prod, facts["policy"],
                        kind=facts["kind"], details=details, distribution=facts.get("distribution"),
                        reward=rew)


def _reach_back(chain: sp.csr_array, target: np.ndarray) -> np.ndarray:
    """States of the chain that reach *target* (plain scipy, used by both verify and recheck)."""
    n = chain.shape[0]
    tgt = np.flatnonzero(target)
    coo = chain.tocoo()
    keep = coo.data > 0
    rows = np.concatenate([coo.col[keep], np.full(len(tgt), n)])
    cols = np.concatenate([coo.row[keep], tgt])
    g = sp.csr_array((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n + 1, n + 1))
    order = csgraph.breadth_first_order(g, n, directed=True, return_predecessors=False)
    out = np.zeros(n + 1, dtype=bool)
    out[order] = True
    return out[:n] | np.asarray(target, dtype=bool)


def recheck_certificate(model: MDP, automaton: RabinAutomaton, policy: Any,
                        certificate: Certificate) -> bool:
    """Re-check *certificate* from the model, the automaton and the policy alone.

    Checks that every listed BSCC is reachable, closed and strongly connected in
    the induced chain; that its accept / reject claim holds pair by pair; that
    every reachable state reaches a listed BSCC (so no BSCC is missing); that
    ``probability_one`` / ``probability_zero`` match the listed BSCCs; and that
    the probability agrees with a fresh linear solve within
    :data:`PROBABILITY_TOLERANCE`. Returns False on the first failed check.
    """
    product = build_product(model, automaton)
    try:
        space, chain, _facts = _chain_of(product, policy)
    except PolicyError:
        return False
    chain = _positive(chain)
    n = space.n
    s0 = space.initial
    order = csgraph.breadth_first_order(chain, s0, directed=True, return_predecessors=False)
    reach = np.zeros(n, dtype=bool)
    reach[order] = True
    width = space.width
    listed = np.zeros(n, dtype=bool)
    acc = np.zeros(n, dtype=bool)
    for rec in certificate.bsccs:
        rows = np.asarray(rec.states, dtype=np.int64)
        if rows.ndim != 2 or rows.shape[1] != width or len(rows) == 0:
            return False
        ids = space.ids(rows)
        if np.any(ids < 0) or not reach[ids].all() or listed[ids].any():
            return False
        member = np.zeros(n, dtype=bool)
        member[ids] = True
        sub = chain[ids]
        if not member[sub.indices].all():  # not closed
            return False
        seen = csgraph.breadth_first_order(chain[ids][:, ids], 0, directed=True,
                                           return_predecessors=False)
        if len(seen) != len(ids):  # not strongly connected (closed + all reachable from one state)
            return False
        ok_pairs = [not fin[ids].any() and all(m[ids].any() for m in inf) for fin, inf in space.pairs]
        if rec.accepting:
            if rec.pair is None or not 0 <= rec.pair < len(ok_pairs) or not ok_pairs[rec.pair]:
                return False
            acc[ids] = True
        elif any(ok_pairs):
            return False
        listed[ids] = True
    if not _reach_back(chain, listed)[reach].all():
        return False
    rej = listed & ~acc
    can_acc = _reach_back(chain, acc)
    can_rej = _reach_back(chain, rej)
    if certificate.probability_one != bool(not can_rej[s0]):
        return False
    if certificate.probability_zero != bool(not can_acc[s0]):
        return False
    if certificate.probability_one and certificate.probability != 1.0:
        return False
    if certificate.probability_zero and certificate.probability != 0.0:
        return False
    # fresh solve over the reachable transient states
    ts = np.flatnonzero(reach & ~listed)
    if can_acc[s0] and can_rej[s0]:
        p_t = chain[ts]
        a = (sp.identity(len(ts), format="csc") - p_t[:, ts]).tocsc()
        b = p_t @ acc.astype(np.float64)
        # iterative first on large chains (a direct LU can fill in badly), accepted only at a
        # residual of 1e-12, else the LU (ltlmdp.linalg's one fallback)
        x, _used = linalg.solve(a, b, method="iterative" if len(ts) > 5000 else "direct",
                                atol=1e-12, inner_rtol=1e-14)
        i0 = int(np.searchsorted(ts, s0))
        if abs(float(x[i0]) - certificate.probability) > PROBABILITY_TOLERANCE:
            return False
    return True


def require_recheck(model: MDP, automaton: RabinAutomaton, policy: Any, certificate: Certificate,
                    what: str = "the policy") -> None:
    """:func:`recheck_certificate`, raising :class:`~ltlmdp.errors.InconsistencyError` if it fails."""
    if not recheck_certificate(model, automaton, policy, certificate):
        raise InconsistencyError(
            f"the certificate of {what} (probability {certificate.probability:.12g}, "
            f"{len(certificate.bsccs)} BSCC(s)) does not re-check against the model, the "
            "automaton and the policy")


def require_within_pmax(verification: Any, result: Any, what: str = "the policy") -> None:
    """Raise :class:`~ltlmdp.errors.InconsistencyError` if a verified policy contradicts Pmax.

    *verification* has ``probability``, ``probability_one`` and ``probability_zero``
    (a :class:`Verification` or a :class:`Certificate`); *result* is a
    :class:`checker.MaxProbResult` on the same product (or one whose automaton
    accepts the same runs). No policy exceeds Pmax: not its probability beyond
    the upper bound plus :data:`PROBABILITY_TOLERANCE`, not probability one by
    graph when Pmax is not one by graph, and Pmax cannot be zero by graph when
    the policy's probability is not zero by graph.
    """
    p = float(verification.probability)
    if p > float(result.upper) + PROBABILITY_TOLERANCE:
        raise InconsistencyError(
            f"{what} is certified with probability {p:.12g}, above Pmax {result.pmax:.12g} "
            f"(upper bound {result.upper:.12g})")
    if verification.probability_one and not result.probability_one:
        raise InconsistencyError(
            f"{what} reaches probability 1 by graph, but the graph analysis of Pmax "
            f"({result.pmax:.12g}) says no policy does")
    if result.probability_zero and not verification.probability_zero:
        raise InconsistencyError(
            f"Pmax is 0 by graph, but {what} has probability {p:.12g} (not 0 by graph)")



# ------------------------------------------------------------------ rewards of a policy
@dataclass(frozen=True, eq=False)
class InducedChain:
    """The Markov chain a policy induces, as a model.

    Attributes
    ----------
    mdp : MDP
        Of kind ``"dtmc"`` (one choice per state), with the model's labels (``"init"``
        marks the chain's initial state alone), state valuations and reward structures
        carried over to each chain state from its model state: the state reward of a chain state is its model state's, its action
        reward that of the choice the policy takes there (for a stochastic policy the
        expectation over its choices: the same expected reward at every step, so the same
        expected discounted, cumulative, reachability and long-run rewards; not the same
        distribution of the accumulated reward, which a reward bound reads). Its initial
        state is the chain's.
    mdp_state, automaton_state : ndarray of int64
        The model state and automaton state of each chain state (automaton state 0 for a
        policy of a model given without a product).
    memory : ndarray of int64 or None
        The memory state of each chain state of a controller.
    initial : int
    product : Product
        The product the chain's states refer to: the one given, or for a
        :class:`FiniteMemoryController` the product with its memory.
    memory_size : int
        Memory states of a :class:`~checker.policies.kinds.ProductController` (chain state
        ``p * memory_size + m``), 0 otherwise.
    kind : str
        The policy's kind, as ``Verification.kind``.
    """

    mdp: MDP
    mdp_state: np.ndarray
    automaton_state: np.ndarray
    memory: np.ndarray | None
    initial: int
    product: Product
    memory_size: int = 0
    own_product: bool = True
    kind: str = "product"


def _trivial_product(model: MDP) -> Product:
    """*model* as a product with a one-state automaton that reads nothing (a policy of the
    model is then a policy of this product, and its chain lives on the model's states)."""
    aut = RabinAutomaton.from_table([], [[0]], 0, [])
    return build_product(model, aut)


def induced_model(product_or_model: Product | MDP, policy: Any) -> InducedChain:
    """The induced chain of *policy* (any kind :func:`verify_policy` takes; on a model
    without a product: a :class:`MemorylessPolicy` or a :class:`FiniteMemoryController`)
    as a model with the rewards and labels carried over (:class:`InducedChain`)."""
    product = product_or_model if isinstance(product_or_model, Product) else _trivial_product(
        product_or_model)
    space, chain, facts = _chain_of(product, policy)
    return _induced(space, chain, facts)


def _induced(space: _Space, chain: sp.csr_array, facts: dict) -> InducedChain:
    from ltlmdp.mdp import StateValuations, index_dtype

    prod = space.product
    model = prod.model
    n = space.n
    ids = np.arange(n)
    if space.pm:
        p_of = ids // space.pm
        memory = ids % space.pm
    else:
        p_of = ids
        memory = None
    s_of = prod.state_mdp[p_of].astype(np.int64)
    q_of = prod.state_aut[p_of].astype(np.int64)
    if space.nm:     # a controller of the model: its memory folded into the automaton state
        memory, q_of = q_of % space.nm, q_of // space.nm
    origin = prod.choice_origin
    rows = facts.get("rows")
    arew = {}
    if rows is not None:
        m_choice = origin[np.asarray(rows, dtype=np.int64)]
        for k, v in model.action_rewards.items():
            arew[k] = np.asarray(v, dtype=np.float64)[m_choice]
    else:            # stochastic: the expectation over the policy's choices
        w = facts["distribution"]
        for k, v in model.action_rewards.items():
            arew[k] = w @ np.asarray(v, dtype=np.float64)[origin]
    srew = {k: np.asarray(v, dtype=np.float64)[s_of] for k, v in model.state_rewards.items()}
    labels = {k: np.asarray(v)[s_of] for k, v in model.labels.items()}
    init = np.zeros(n, dtype=bool)        # ("init": the chain's one initial state)
    init[int(space.initial)] = True
    labels["init"] = init
    val = model.valuations
    if val is not None:
        val = StateValuations(val.names, val.values[s_of], val.is_bool, val.definitions)
    chain = _positive(chain)
    chain.sort_indices()
    mdp = MDP.from_trusted_arrays(
        np.arange(n + 1, dtype=index_dtype(n)), chain.indptr.astype(index_dtype(chain.nnz)),
        chain.indices.astype(index_dtype(n)), chain.data.astype(np.float64),
        np.zeros(n, dtype=np.int32), ("policy",), labels=labels, initial=int(space.initial),
        state_rewards=srew, kind="dtmc", valuations=val, action_rewards=arew)
    return InducedChain(mdp, s_of, q_of, memory, int(space.initial), prod, space.pm,
                        own_product=space.nm == 0, kind=facts["kind"])


@dataclass(frozen=True)
class ModelReward:
    """An expected reward of a reward structure of the model, under a policy.

    *kind* is one of

    - ``"discounted"``: ``E[sum_t gamma^t r_t]`` (PRISM 4.11 / Storm ``Cdiscount=gamma``);
    - ``"reachability"``: ``E[sum_{t < T} r_t]``, ``T`` the first step in *target* (a
      label name or a mask over model states); infinite where the target is reached with
      probability below 1 (PRISM's ``R=? [ F target ]``);
    - ``"cumulative"``: ``E[sum_{t < steps} r_t]`` (``C<=steps``);
    - ``"long-run"``: the long-run average reward (``S``, ``LRA``).

    ``r_t`` is the state reward of the state of step ``t`` plus the action reward of the
    choice taken there, of the reward structure *structure* (None: the model's first).
    """

    kind: str
    structure: str | None = None
    gamma: float | None = None
    target: Any = None
    steps: int | None = None


@dataclass(frozen=True)
class ProductReturn:
    """A discounted return with a reward and a discount per state of a product (the
    learners' own objectives, ``docs/learn.md``).

    *reward*, *discount* (a number or an array) and *stop* (a mask; None: nothing stops)
    are over product states, shape ``(n_product,)``, or over (product state, memory)
    pairs of a :class:`~checker.policies.kinds.ProductController`, shape ``(n_product,
    n_memory)``. With ``x = (p, m)`` the chain state left and ``x' = (p', m')`` the one
    entered (``m'`` the memory after its update on entering ``p'``), the return is

    - ``on="left"``: ``V(x) = sum_x' P(x, x') [not stop(p', m)] (reward(p, m) +
      discount(p, m) V(x'))``: the reward and discount of the state left;
    - ``on="entered"``: ``V(x) = sum_x' P(x, x') [not stop(p', m)] (reward(p', m) +
      discount(p', m) V(x'))``: those of the state entered, in the memory the step was
      taken in (before the update on entering it);

    a step into a *stop* state earns nothing and ends the return. With no *stop*,
    ``on="left"`` is ``V = reward + discount P V``: the paper's utility ``sum_n gamma^n
    P^n W`` for a constant discount.
    """

    reward: Any
    discount: Any
    stop: Any = None
    on: str = "left"


@dataclass(frozen=True, eq=False)
class RewardResult:
    """The expected reward of a policy: at the chain's initial state ``value`` with sound
    bounds ``[lower, upper]`` (``inf`` where it diverges), and ``values`` over the chain's
    states (:class:`InducedChain`)."""

    value: float
    lower: float
    upper: float
    values: np.ndarray
    kind: str

    @property
    def infinite(self) -> bool:
        return not np.isfinite(self.value)

    def to_json(self) -> dict:
        """``value`` and ``bounds`` (``null`` where infinite, with ``infinite: true``: JSON
        has no infinity), ``kind``."""
        def num(x: float):
            return float(x) if np.isfinite(x) else None

        return {"kind": self.kind, "value": num(self.value), "infinite": self.infinite,
                "bounds": [num(self.lower), num(self.upper)]}


def policy_reward(product_or_model: Product | MDP, policy: Any, reward: Any) -> RewardResult:
    """The expected reward *reward* (a :class:`ModelReward` or a :class:`ProductReturn`)
    of *policy* on *product_or_model* (a product, or a model for a memoryless policy or a
    controller of it), exact up to floating point, with sound bounds."""
    return _evaluate(induced_model(product_or_model, policy), reward)


def _evaluate(ch: InducedChain, reward: Any) -> RewardResult:
    """One home for the rewards of an induced chain (at merge: the reward engine of the
    property checker answers :class:`ModelReward` on ``ch.mdp``)."""
    if isinstance(reward, ProductReturn):
        v, lo, hi = _product_return(ch, reward)
        kind = "return"
    elif isinstance(reward, ModelReward):
        v, lo, hi = _model_reward(ch, reward)
        kind = reward.kind
    else:
        raise PolicyError(f"reward= takes a ModelReward or a ProductReturn, not "
                          f"{type(reward).__name__}")
    s0 = ch.initial
    v.setflags(write=False)
    return RewardResult(float(v[s0]), float(lo[s0]), float(hi[s0]), v, kind)


def _structure(model: MDP, name: str | None) -> np.ndarray:
    """State plus action reward of each state of the chain *model* (one choice per state)."""
    names = list(dict.fromkeys([*model.state_rewards, *model.action_rewards]))
    if name is None:
        if not names:
            raise PolicyError("the model has no reward structure")
        name = names[0]
    if name not in names:
        from ltlmdp.util import did_you_mean

        raise PolicyError(f"the model has no reward structure {name!r}{did_you_mean(name, names)}"
                          f" (its structures: {', '.join(map(repr, names)) or 'none'})")
    r = np.zeros(model.n_states)
    if name in model.state_rewards:
        r += model.state_rewards[name]
    if name in model.action_rewards:
        r += model.action_rewards[name]
    return r


def _model_reward(ch: InducedChain, spec: ModelReward) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m = ch.mdp
    n = m.n_states
    P = m.matrix
    r = _structure(m, spec.structure)
    if spec.kind == "discounted":
        g = _discount(spec.gamma, n, closed=False)
        return _linear_return(P, r, g, np.zeros(n, dtype=bool), "left")
    if spec.kind == "cumulative":
        k = spec.steps
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
            raise PolicyError(f"cumulative reward: steps must be an integer >= 0, got {k!r}")
        v = np.zeros(n)
        mag = np.zeros(n)
        for _ in range(int(k)):
            v = r + P @ v
            mag = np.abs(r) + P @ mag
        err = linalg.ROUNDING * (int(k) + 1) * mag
        return v, v - err, v + err
    if spec.kind == "long-run":
        from checker.longrun import long_run_average

        v, lo, hi = long_run_average(m, r, None)
        return np.array(v), np.array(lo), np.array(hi)
    if spec.kind == "reachability":
        from checker.graph import prob01

        t = spec.target
        if isinstance(t, str):
            target = np.asarray(m.label_mask(t), dtype=bool)
        else:
            tm = np.asarray(t, dtype=bool)
            if tm.shape != (ch.product.model.n_states,):
                raise PolicyError(f"the target is a mask of shape {tm.shape}; expected one entry "
                                  f"per model state ({ch.product.model.n_states})")
            target = tm[ch.mdp_state]
        _p0, p1 = prob01(m, target)
        v = np.full(n, np.inf)
        v[target] = 0.0
        lo, hi = v.copy(), v.copy()
        ts = np.flatnonzero(p1 & ~target)       # surely reach the target: a finite reward
        if len(ts):
            a = (sp.identity(len(ts), format="csr") - P[ts][:, ts]).tocsr()
            x, err, _how = linalg.solve_with_error(a, r[ts])
            v[ts], lo[ts], hi[ts] = x, x - err, x + err
        return v, lo, hi
    raise PolicyError(f"unknown reward kind {spec.kind!r} (expected discounted, reachability, "
                      "cumulative or long-run)")


def _discount(gamma: Any, n: int, *, closed: bool) -> np.ndarray:
    g = np.broadcast_to(np.asarray(gamma, dtype=np.float64), (n,)).copy() if gamma is not None else None
    if g is None or not np.all(np.isfinite(g)) or np.any(g < 0) or np.any(g > 1) or (
            not closed and np.any(g >= 1)):
        raise PolicyError(f"a discount must be in [0, 1{']' if closed else ')'}, got {gamma!r}")
    return g


def _over_pairs(ch: InducedChain, a: Any, what: str, dtype) -> np.ndarray:
    """An array over product states (or (product state, memory) pairs of a product
    controller) as one value per pair ``p * n_memory + m`` (per product state without
    memory): the chain's own states."""
    if not ch.own_product:
        raise PolicyError(f"{what} over product states needs a policy of the product (a "
                          "product policy, an RL kind or a ProductController), not a controller "
                          "of the model with its own memory")
    n_p = ch.product.n_states
    arr = np.asarray(a, dtype=dtype)
    pm = max(ch.memory_size, 1)
    if arr.ndim == 0:
        return np.full(n_p * pm, arr.item(), dtype=dtype)
    if arr.shape == (n_p,):
        return np.repeat(arr, pm)
    if ch.memory_size and arr.shape == (n_p, pm):
        return arr.reshape(-1)
    want = f"({n_p},) or ({n_p}, {pm}) (product states, memory)" if ch.memory_size else \
        f"({n_p},) (product states)"
    raise PolicyError(f"{what} has shape {arr.shape}; expected {want}")


def _product_return(ch: InducedChain, spec: ProductReturn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if spec.on not in ("left", "entered"):
        raise PolicyError(f"on= must be 'left' or 'entered', not {spec.on!r}")
    r = _over_pairs(ch, spec.reward, "the reward", np.float64)
    if not np.all(np.isfinite(r)):
        raise PolicyError("the reward must be finite")
    g = _discount(_over_pairs(ch, spec.discount, "the discount", np.float64), len(r), closed=True)
    stop = (np.zeros(len(r), dtype=bool) if spec.stop is None
            else _over_pairs(ch, spec.stop, "stop", bool))
    return _linear_return(ch.mdp.matrix, r, g, stop, spec.on, max(ch.memory_size, 1))


def _linear_return(P: sp.csr_array, r: np.ndarray, g: np.ndarray, stop: np.ndarray, on: str,
                   pm: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``V`` of :class:`ProductReturn` on the chain *P* whose state ``x`` is the pair
    ``p * pm + m``, *r*, *g*, *stop* over those pairs: ``(I - M) V = b``, the entry
    ``x -> x'`` of ``M`` being ``P(x, x') [not stop(p', m)]`` times the discount of the
    state left (``g(x)``, *on* "left") or entered (``g(p', m)``, "entered"), and ``b`` the
    expected reward of the step likewise.

    A state *leaks* when its row of ``M`` sums below 1 by the graph: a discount below 1
    or a step into *stop*. From a state that reaches no leak (a discount of 1 on a cycle
    that never ends) the return is 0 where no reward is reachable and infinite otherwise
    (as is the return of every state that reaches such a state; rewards of both signs
    there have no return: an error). Elsewhere the system is a nonsingular M-matrix,
    solved with a componentwise error bound (:func:`ltlmdp.linalg.solve_with_error`)."""
    n = P.shape[0]
    P = _positive(P)
    src = np.repeat(np.arange(n), np.diff(P.indptr))
    dst = P.indices.astype(np.int64)
    ent = (dst // pm) * pm + src % pm           # (entered product state, memory of the step)
    go = ~stop[ent]
    w = P.data * go
    if on == "left":
        gt = g[src]
        b = r * np.bincount(src, weights=w, minlength=n)
    else:
        gt = g[ent]
        b = np.bincount(src, weights=w * r[ent], minlength=n)
    leak = np.zeros(n, dtype=bool)
    leak[src[~go | (gt < 1.0)]] = True
    keep = (w * gt) > 0
    M = sp.csr_array(((w * gt)[keep], (src[keep], dst[keep])), shape=(n, n))
    v = np.zeros(n)
    lo, hi = v.copy(), v.copy()
    ok = _reach_back(M, leak)
    if not ok.all():
        bad = _reach_back(M, ~ok & (b != 0))        # a reward on a cycle that never ends
        if bad.any():
            signs = np.sign(b[~ok & (b != 0)])
            if signs.min() != signs.max():
                raise PolicyError("the return diverges (rewards of both signs on cycles whose "
                                  "discount is 1 and that never stop)")
            v[bad] = lo[bad] = hi[bad] = np.inf * signs[0]
            ok &= ~bad
    ts = np.flatnonzero(ok)
    if len(ts):
        a = (sp.identity(len(ts), format="csr") - M[ts][:, ts]).tocsr()
        x, err, _how = linalg.solve_with_error(a, b[ts])
        v[ts], lo[ts], hi[ts] = x, x - err, x + err
    return v, lo, hi
