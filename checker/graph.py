"""Graph analysis of MDPs: SCCs, bottom SCCs, end components, attractors, Prob0/Prob1 sets.

Everything here is qualitative: no floating-point number decides an answer. The
functions take an :class:`~ltlmdp.mdp.MDP` (the product is one) and boolean
masks over states (``restrict``) or over choice rows (``choices``), and they are
vectorised: each pass over the transitions is one numpy / scipy operation.

Naming follows PRISM and Storm, for a target set T:

- :func:`prob0a` -- states where *every* scheduler reaches T with probability 0 (Pmax = 0)
- :func:`prob0e` -- states where *some* scheduler reaches T with probability 0 (Pmin = 0)
- :func:`prob1e` -- states where *some* scheduler reaches T with probability 1 (Pmax = 1)
- :func:`prob1a` -- states where *every* scheduler reaches T with probability 1 (Pmin = 1)
- :func:`prob01` -- the pair a reachability question needs: (prob0a, prob1e) for the
  maximum, (prob0e, prob1a) for the minimum, each searched once
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from ltlmdp.mdp import MDP, index_dtype
from ltlmdp.util import concat_ranges, unit_weights

__all__ = [
    "MECDecomposition",
    "state_graph",
    "sccs",
    "sccs_within",
    "component_layers",
    "bottom_sccs",
    "mec_decomposition",
    "can_reach",
    "reachable",
    "attractor_distance",
    "prob0a",
    "prob0e",
    "prob1e",
    "prob1a",
    "prob01",
    "choices_inside",
    "group_argmin",
]


def _as_mask(mask: np.ndarray | None, n: int, default: bool = True) -> np.ndarray:
    if mask is None:
        return np.full(n, default, dtype=bool)
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != (n,):
        raise ValueError(f"mask has shape {mask.shape}, expected ({n},)")
    return mask


#: transitions per block where a full-length int64 temporary would be needed otherwise
_BLOCK = 1 << 16


def _index_type(n: int, nnz: int):
    return index_dtype(max(n, nnz))


def _segment_reduce(op: np.ufunc, values: np.ndarray, starts: np.ndarray, out: np.ndarray
                    ) -> np.ndarray:
    """Into *out* (length ``len(starts) - 1``): ``op`` over each segment
    ``starts[k]:starts[k + 1]`` of *values* (*starts* non-decreasing, ending at
    ``len(values)``), in *out*'s dtype; an empty segment gets 0 (False)."""
    out[:] = 0
    if len(values):
        # reduceat gives an empty segment its next element and cannot start at the very
        # end: the segments from the last one with an entry on stay 0
        last = int(np.searchsorted(starts, len(values), side="left"))
        op.reduceat(values, starts[:last], dtype=out.dtype, out=out[:last])
        out[:last][starts[1:last + 1] == starts[:last]] = 0
    return out


def _segment_counts(mask: np.ndarray, starts: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Into *out*: the marked entries of the boolean *mask* in each segment (see
    :func:`_segment_reduce`), counted in *out*'s dtype (no int64 copy per segment)."""
    return _segment_reduce(np.add, mask, starts, out)


def _forward(mdp: MDP, keep: np.ndarray | None = None, *, int8: bool = False,
             extra: np.ndarray | None = None) -> sp.csr_array:
    """The state graph as a CSR built without sorting: one edge per kept transition.

    A state's transitions are contiguous in the model (its choices' rows are), so
    the model's own arrays are already the CSR of the state graph; *keep* (a
    mask over transitions) only drops entries. Parallel edges are kept; the
    csgraph routines do not mind them. The edge weights are a zero-stride view of
    float64 ones (:func:`ltlmdp.util.unit_weights`), which csgraph uses without
    a copy; with *int8* they are int8 ones (csgraph then converts them), which
    :func:`scipy.sparse.csgraph.connected_components` needs: with strong
    connection and float64 data it can loop forever (scipy 1.17.1, seen on a
    10-node graph with parallel edges). With *extra* (a mask over states) the
    graph has a node ``n`` more, with an edge from each of those states to it.
    """
    n = mdp.n_states
    t_start = mdp.indptr[mdp.row_starts]
    size = n if extra is None else n + 1
    n_extra = 0 if extra is None else int(np.count_nonzero(extra))
    n_kept = len(mdp.succ) if keep is None else int(np.count_nonzero(keep))
    it = _index_type(size + 1, n_kept + n_extra + 1)
    if keep is None and extra is None:
        # (the model's own successor array when its type is the index type: no copy)
        indptr, indices = t_start.astype(it, copy=False), mdp.succ.astype(it, copy=False)
    else:
        # kept transitions per state (in the index type: no int64 copy per state),
        # then the extra edge
        indptr = np.zeros(size + 1, dtype=it)
        per_state = indptr[1:n + 1]
        if keep is None:
            np.subtract(t_start[1:], t_start[:-1], out=per_state, casting="unsafe")
        else:
            _segment_counts(keep, t_start, per_state)
        if extra is not None:
            per_state += extra
        np.cumsum(per_state, out=per_state)
        if extra is not None:
            indptr[n + 1] = indptr[n]
        del t_start, per_state
        kept = np.empty(n_kept, dtype=it)  # the kept successors, copied block by block
        pos = 0
        for a in range(0, len(mdp.succ), _BLOCK):
            part = mdp.succ[a:a + _BLOCK]
            if keep is not None:
                part = part[keep[a:a + _BLOCK]]
            kept[pos:pos + len(part)] = part
            pos += len(part)
        if extra is None:
            indices = kept
        else:
            # each state's kept edges, then (for marked states) its edge to node n
            indices = np.empty(n_kept + n_extra, dtype=it)
            slot = np.ones(n_kept + n_extra, dtype=bool)
            slot[indptr[1:n + 1][extra] - 1] = False
            indices[slot] = kept
            del kept
            np.logical_not(slot, out=slot)
            indices[slot] = n
            del slot
    data = np.ones(len(indices), dtype=np.int8) if int8 else unit_weights(len(indices))
    return sp.csr_array((data, indices, indptr), shape=(size, size))


def _simple(g: sp.csr_array) -> sp.csr_array:
    """*g* (int8 data, arrays of its own) without parallel edges, with unit weights.

    What :func:`scipy.sparse.csgraph.connected_components` needs (see :func:`_forward`),
    merged in place instead of by csgraph's float64 copy of the graph.
    """
    g.sum_duplicates()
    return sp.csr_array((unit_weights(g.nnz), g.indices, g.indptr), shape=g.shape)


def _reverse_from(mdp: MDP, keep: np.ndarray | None, target: np.ndarray) -> sp.csr_array:
    """The reversed state graph of the kept transitions, plus a node ``n`` with an edge to each target."""
    fwd = _forward(mdp, keep, int8=True, extra=np.asarray(target, dtype=bool))
    rev = fwd.T.tocsr()  # the CSR of the reverse graph (int8 data: 1 byte per edge)
    del fwd
    return sp.csr_array((unit_weights(rev.nnz), rev.indices, rev.indptr), shape=rev.shape)


def _bfs_depth(g: sp.csr_array, start: int) -> np.ndarray:
    """Breadth-first depth of every node from *start* (``-1``: unreached), without a heap.

    Depths come from the BFS tree by pointer jumping (log of the depth passes).
    """
    order, pred = csgraph.breadth_first_order(g, start, directed=True, return_predecessors=True)
    n = g.shape[0]
    depth = np.full(n, -1, dtype=np.int64)
    anc = pred[order].astype(np.int64)
    anc[0] = start
    # positions in *order* of the ancestors, so that all work stays on reached nodes
    pos = np.empty(n, dtype=np.int64)
    pos[order] = np.arange(len(order))
    anc = pos[anc]
    d = np.ones(len(order), dtype=np.int64)
    d[0] = 0
    while True:
        nxt = anc[anc]
        d += d[anc]
        if np.array_equal(nxt, anc):
            break
        anc = nxt
    depth[order] = d
    return depth


def choices_inside(mdp: MDP, states: np.ndarray, choices: np.ndarray | None = None) -> np.ndarray:
    """Mask of the choices (among *choices*) of states in *states* whose successors all lie in *states*."""
    states = _as_mask(states, mdp.n_states)
    ok = _as_mask(choices, mdp.n_choices) & states[mdp.choice_state]
    leaving = ~states[mdp.succ]
    if leaving.any():
        ok &= ~_choice_any(mdp, leaving)
    return ok


def _choice_any(mdp: MDP, trans: np.ndarray) -> np.ndarray:
    """Per choice: whether any of its transitions is marked in *trans* (a segment OR over
    each choice's contiguous row; no per-transition choice index)."""
    return _segment_reduce(np.logical_or, trans, mdp.indptr, np.zeros(mdp.n_choices, dtype=bool))


def _spread(mask: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """The boolean *mask* (one entry per segment) repeated over its segment
    ``starts[k]:starts[k + 1]`` (*starts* non-decreasing, from 0).

    Marks where the value changes and takes a running sum in int8 (1 byte per
    entry), instead of :func:`numpy.repeat` and its int64 copy of the segment lengths.
    """
    mask = np.asarray(mask, dtype=bool)
    step = np.zeros(int(starts[-1]) + 1, dtype=np.int8)
    change = np.flatnonzero(mask[1:] != mask[:-1]) + 1   # segments whose value differs from the previous
    if len(mask) and mask[0]:
        change = np.concatenate(([0], change))
    # +1 where a True run begins, -1 where a False run begins; empty segments may share
    # a start, so the changes are added (their sum is the value of the last of them)
    np.add.at(step, starts[change], np.where(mask[change], 1, -1).astype(np.int8))
    out = np.cumsum(step[:-1], dtype=np.int8)
    return out.view(bool)


def _by_transition(mdp: MDP, per_choice: np.ndarray) -> np.ndarray:
    """*per_choice* repeated for each transition of the choice."""
    if np.asarray(per_choice).dtype == bool:
        return _spread(per_choice, mdp.indptr)
    return np.repeat(per_choice, np.diff(mdp.indptr))


def _by_transition_of_state(mdp: MDP, per_state: np.ndarray) -> np.ndarray:
    """*per_state* repeated for each transition of the state (its choices' rows are contiguous)."""
    if np.asarray(per_state).dtype == bool:
        return _spread(per_state, mdp.indptr[mdp.row_starts])
    return np.repeat(per_state, np.diff(mdp.indptr[mdp.row_starts]))


def state_graph(mdp: MDP, choices: np.ndarray | None = None) -> sp.csr_array:
    """The state graph: an edge s -> t iff some allowed choice of s has successor t.

    Parameters
    ----------
    mdp : MDP
    choices : bool mask over choices, optional
        Only these choices contribute edges (default: all).

    Returns
    -------
    csr_array of shape (n_states, n_states) with int8 ones.
    """
    n = mdp.n_states
    src = _by_transition_of_state(mdp, np.arange(n, dtype=np.int64))
    dst = mdp.succ
    if choices is not None:
        keep = _by_transition(mdp, np.asarray(choices, dtype=bool))
        src, dst = src[keep], dst[keep]
    g = sp.csr_array((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(n, n))
    g.sum_duplicates()
    return g


def _graph(g: MDP | sp.sparray | sp.spmatrix) -> sp.csr_array:
    """The graph of *g*: an edge per stored entry that is not 0 (an explicit 0 is no edge)."""
    if isinstance(g, MDP):
        return state_graph(g)
    out = sp.csr_array(g)
    if out.nnz and not np.all(out.data != 0):
        out = out.copy()
        out.eliminate_zeros()
    return out


def sccs(graph: MDP | sp.sparray | sp.spmatrix) -> tuple[int, np.ndarray]:
    """Strongly connected components, as ``(n_components, labels)`` (scipy's convention).

    Parameters
    ----------
    graph : MDP or square sparse matrix
        An MDP stands for its state graph (:func:`state_graph`); in a matrix,
        every stored entry other than 0 is an edge.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> n, lab = sccs(sp.csr_array([[0, 1, 0], [1, 0, 1], [0, 0, 0]]))
    >>> n, bool(lab[0] == lab[1]), bool(lab[1] == lab[2])
    (2, True, False)
    """
    g = _graph(graph)
    n, labels = csgraph.connected_components(g, directed=True, connection="strong")
    return int(n), labels.astype(np.int64)


def sccs_within(mdp: MDP, states: np.ndarray) -> tuple[int, np.ndarray]:
    """Strongly connected components of the transitions among *states* (a mask), as
    ``(n_components, labels)`` with one label (``0 .. n_components - 1``) per state of
    the mask, in state order.

    One boolean per transition and the kept part of the state graph (int8, indices in
    int32 when they fit), not a copy of the model's arrays.

    Examples
    --------
    >>> from ltlmdp.mdp import MDPBuilder
    >>> b = MDPBuilder(); _ = b.add_states(3)
    >>> b.add_choice(0, "a", {1: 1.0}); b.add_choice(1, "a", {0: 0.5, 2: 0.5})
    >>> b.add_choice(2, "a", {1: 1.0})
    >>> n, lab = sccs_within(b.build(), np.array([True, True, False]))
    >>> n, bool(lab[0] == lab[1])
    (1, True)
    """
    states = _as_mask(states, mdp.n_states)
    keep = _kept_transitions(mdp, None, states)
    g = _simple(_forward(mdp, keep, int8=True))
    del keep
    _, labels = csgraph.connected_components(g, directed=True, connection="strong")
    del g
    uniq, inv = np.unique(labels[states], return_inverse=True)
    return len(uniq), inv.astype(np.int64, copy=False)


def component_layers(n_comp: int, comp: np.ndarray, src: np.ndarray, dst: np.ndarray, what: str):
    """The components ``0 .. n_comp - 1`` of the states (*comp*: each state's) in layers of a
    topological order of the component graph, successors first: each layer (an array of
    component numbers, yielded) is every component whose successors (along the edges
    ``src -> dst`` between states) are all in earlier layers (Kahn's algorithm,
    vectorised: only the edges into a layer are looked at after it). The graph is known
    in advance, so the caller may solve each layer before asking for the next.

    Raises :class:`~ltlmdp.errors.InconsistencyError` (naming *what*) when some components
    are never ready: the graph of components is then not acyclic (not a graph of SCCs)."""
    from ltlmdp.errors import InconsistencyError

    comp = np.asarray(comp)
    k = len(comp)
    cross = comp[src] != comp[dst]
    e_src, e_dst = comp[src[cross]], np.asarray(dst)[cross]
    del cross
    order = np.argsort(e_dst, kind="stable")
    e_src, e_dst = e_src[order], e_dst[order]
    in_start = np.searchsorted(e_dst, np.arange(k + 1))
    del e_dst, order
    pending = np.bincount(e_src, minlength=n_comp)
    size = np.bincount(comp, minlength=n_comp)
    by_comp = np.argsort(comp, kind="stable")
    comp_start = np.concatenate([[0], np.cumsum(size)])
    ready = np.flatnonzero(pending == 0)
    done = 0
    while len(ready):
        yield ready
        batch = by_comp[concat_ranges(comp_start[ready], size[ready])]
        done += len(ready)
        hit = e_src[concat_ranges(in_start[batch], in_start[batch + 1] - in_start[batch])]
        if len(hit):
            touched, dec = np.unique(hit, return_counts=True)
            pending[touched] -= dec
            ready = touched[pending[touched] == 0]
        else:
            ready = hit
    if done != n_comp:
        raise InconsistencyError(f"the component graph of {what} is not acyclic ({done} of "
                                 f"{n_comp} components solved)")


def bottom_sccs(graph: MDP | sp.sparray | sp.spmatrix) -> tuple[int, np.ndarray, np.ndarray]:
    """SCCs and which of them are bottom (no edge leaves them).

    Returns
    -------
    n_components : int
    labels : ndarray of int64, the component of each node
    is_bottom : ndarray of bool, shape (n_components,)
    """
    g = _graph(graph)
    n, labels = sccs(g)
    coo = g.tocoo()
    leaves = labels[coo.row] != labels[coo.col]
    is_bottom = np.ones(n, dtype=bool)
    is_bottom[labels[coo.row[leaves]]] = False
    return n, labels, is_bottom


@dataclass(frozen=True, eq=False)
class MECDecomposition:
    """The maximal end components of an MDP inside a restriction.

    Attributes
    ----------
    n_mecs : int
        Number of MECs.
    mec_of_state : ndarray of int32 (int64 from 2**31 states on), shape (n_states,)
        The MEC of each state, ``-1`` for states in no MEC.
    choices : ndarray of bool, shape (n_choices,)
        The choices that stay inside their state's MEC (the MECs' internal choices).
    """

    n_mecs: int
    mec_of_state: np.ndarray
    choices: np.ndarray

    @property
    def states(self) -> np.ndarray:
        """Mask of the states that lie in some MEC."""
        return self.mec_of_state >= 0

    def members(self, k: int) -> np.ndarray:
        """The states of MEC *k*."""
        return np.flatnonzero(self.mec_of_state == k)


def mec_decomposition(mdp: MDP, restrict: np.ndarray | None = None,
                      choices: np.ndarray | None = None) -> MECDecomposition:
    """Maximal end components of *mdp* inside the states *restrict* (and choices *choices*).

    An end component is a set of states C with, for each of its states, a
    nonempty set of choices whose successors all lie in C, such that C is
    strongly connected using those choices. This is the iterated SCC refinement
    of de Alfaro / Baier-Katoen: drop choices that leave the allowed states,
    drop states without a remaining choice, compute SCCs of the remaining
    graph, drop choices that leave their SCC, and repeat until nothing changes.

    Parameters
    ----------
    mdp : MDP
    restrict : bool mask over states, optional
        Only states in the mask may belong to an MEC (default: all states).
    choices : bool mask over choices, optional
        Only these choices may be used (default: all choices).

    Returns
    -------
    MECDecomposition
        ``mec_of_state`` numbers the MECs 0..n_mecs-1; ``choices`` are the choices
        that stay inside their MEC.

    Examples
    --------
    >>> from ltlmdp.mdp import MDPBuilder
    >>> b = MDPBuilder(); _ = b.add_states(3)
    >>> b.add_choice(0, "go", {1: 1.0}); b.add_choice(1, "back", {0: 1.0})
    >>> b.add_choice(1, "out", {2: 1.0}); b.add_choice(2, "out", {2: 0.5, 0: 0.5})
    >>> d = mec_decomposition(b.build(), restrict=[True, True, False])
    >>> d.n_mecs, d.mec_of_state.tolist()
    (1, [0, 0, -1])
    """
    n = mdp.n_states
    state_ok = _as_mask(restrict, n).copy()
    choice_ok = choices_inside(mdp, state_ok, choices)
    cs = mdp.choice_state
    labels = np.full(n, -1, dtype=np.int64)
    while True:
        has_choice = np.bincount(cs[choice_ok], minlength=n) > 0
        state_ok &= has_choice
        choice_ok = choices_inside(mdp, state_ok, choice_ok)
        kept = _by_transition(mdp, choice_ok)
        _, labels = csgraph.connected_components(_simple(_forward(mdp, kept, int8=True)),
                                                 directed=True, connection="strong")
        leaving = _by_transition_of_state(mdp, labels) != labels[mdp.succ]
        leaving &= kept
        del kept
        if not leaving.any():
            if np.array_equal(np.bincount(cs[choice_ok], minlength=n) > 0, state_ok):
                break
            continue
        choice_ok &= ~_choice_any(mdp, leaving)
    # renumber the SCCs of the remaining states 0..k-1, in order of their smallest state
    mec = np.full(n, -1, dtype=index_dtype(n))   # (ids < n)
    if state_ok.any():
        lab = labels[state_ok]
        uniq, first = np.unique(lab, return_index=True)
        order = np.argsort(first, kind="stable")
        rank = np.empty(len(uniq), dtype=np.int64)
        rank[order] = np.arange(len(uniq))
        mec[state_ok] = rank[np.searchsorted(uniq, lab)]
    n_mecs = int(mec.max()) + 1 if state_ok.any() else 0
    choice_ok.setflags(write=False)
    mec.setflags(write=False)
    return MECDecomposition(n_mecs, mec, choice_ok)


def _kept_transitions(mdp: MDP, choices: np.ndarray | None, restrict: np.ndarray | None
                      ) -> np.ndarray | None:
    """Mask of the transitions of allowed choices that stay inside *restrict* (None: all)."""
    keep = None if choices is None else _by_transition(mdp, _as_mask(choices, mdp.n_choices))
    if restrict is not None:
        r = _as_mask(restrict, mdp.n_states)
        inside = r[mdp.succ] & _by_transition_of_state(mdp, r)
        keep = inside if keep is None else keep & inside
    return keep


def attractor_distance(mdp: MDP, target: np.ndarray, *, choices: np.ndarray | None = None,
                       restrict: np.ndarray | None = None) -> np.ndarray:
    """Fewest steps from each state to *target* along allowed choices (existential, graph only).

    A state is at distance ``d`` if some allowed choice has a successor at
    distance ``d - 1``; target states are at distance 0. Paths stay inside
    *restrict*. Unreachable states get ``-1``.
    """
    n = mdp.n_states
    target = _as_mask(target, n)
    if restrict is not None:
        target = target & _as_mask(restrict, n)
    # reversed graph plus a super source (node n) with an edge to every target state
    g = _reverse_from(mdp, _kept_transitions(mdp, choices, restrict), target)
    d = _bfs_depth(g, n)[:n]
    return np.where(d >= 0, d - 1, -1)


def can_reach(mdp: MDP, target: np.ndarray, *, choices: np.ndarray | None = None,
              restrict: np.ndarray | None = None) -> np.ndarray:
    """Mask of states from which some path along allowed choices inside *restrict* reaches *target*."""
    n = mdp.n_states
    target = _as_mask(target, n)
    g = _reverse_from(mdp, _kept_transitions(mdp, choices, restrict), target)
    order = csgraph.breadth_first_order(g, n, directed=True, return_predecessors=False)
    out = np.zeros(n + 1, dtype=bool)
    out[order] = True
    return out[:n] | target


def reachable(mdp: MDP, start: int, *, choices: np.ndarray | None = None) -> np.ndarray:
    """Mask of the states reachable from *start* along allowed choices (forward, graph only).

    With *choices* a policy's rows (a mask over choices, e.g. ``True`` at the
    chosen row of each state), this is the part of the induced chain a run can visit.
    """
    keep = None if choices is None else _as_mask(choices, mdp.n_choices)[mdp.transition_source]
    order = csgraph.breadth_first_order(_forward(mdp, keep), int(start), directed=True,
                                        return_predecessors=False)
    out = np.zeros(mdp.n_states, dtype=bool)
    out[order] = True
    return out


def prob0a(mdp: MDP, target: np.ndarray, restrict: np.ndarray | None = None) -> np.ndarray:
    """States from which every scheduler reaches *target* with probability 0 (Pmax = 0).

    With *restrict*, paths must stay in *restrict* until they reach *target*
    (constrained reachability ``restrict U target``).
    """
    target = _as_mask(target, mdp.n_states)
    r = None if restrict is None else (_as_mask(restrict, mdp.n_states) | target)
    return ~can_reach(mdp, target, restrict=r)


def prob1e(mdp: MDP, target: np.ndarray, restrict: np.ndarray | None = None) -> np.ndarray:
    """States from which some scheduler reaches *target* with probability 1 (Pmax = 1).

    The nested fixpoint ``νU. μR. T ∪ {s ∈ U : ∃ choice ⊆ U reaching R}``; the
    inner least fixpoint is a backward search over the choices that stay in U.
    """
    n = mdp.n_states
    target = _as_mask(target, n)
    if restrict is None:  # first round: all choices stay inside, so U := can_reach(T)
        return _prob1e_from(mdp, target, can_reach(mdp, target))
    return _prob1e_from(mdp, target, _as_mask(restrict, n) | target)


def _prob1e_from(mdp: MDP, target: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The outer fixpoint of :func:`prob1e` started from *u* (a superset of the answer).

    Each round is a pass over the transitions, and the fixpoint may take dozens of
    rounds (32 on the consensus.6 product, each removing 4% of the states), so the
    rounds run on the sub-model of *u* (its states and the choices inside it; the
    others never count again), compacted anew whenever *u* has halved.
    """
    u = u.copy()
    sub, states = mdp, np.arange(mdp.n_states)
    u_sub, t_sub = u, np.asarray(target, dtype=bool)
    while True:
        ok = choices_inside(sub, u_sub)
        r = can_reach(sub, t_sub, choices=ok, restrict=u_sub)
        r &= u_sub
        if np.array_equal(r, u_sub):
            out = np.zeros(mdp.n_states, dtype=bool)
            out[states[u_sub]] = True
            return out
        u_sub = r
        if 4 * np.count_nonzero(u_sub) < 2 * sub.n_states and sub.n_states > 10_000:
            sub, keep = _submodel(sub, u_sub, choices_inside(sub, u_sub))
            states, t_sub, u_sub = states[keep], t_sub[keep], np.ones(len(keep), dtype=bool)


def _submodel(mdp: MDP, states: np.ndarray, choices: np.ndarray) -> tuple[MDP, np.ndarray]:
    """The MDP on *states* (a mask) with the *choices* (a mask; each must stay inside
    *states*), renumbered; returns it and the kept state ids. Labels, names and
    probabilities are not kept (every probability reads 1: each kept transition has
    positive probability in *mdp*): it serves graph searches only. A kept state without
    a kept choice gets none (its row group is empty), which the searches treat as a
    dead end. Indices are int32 when they fit, and nothing is built per transition of
    *mdp* but one boolean mask."""
    keep = np.flatnonzero(states)
    ch_mask = np.asarray(choices, dtype=bool) & states[mdp.choice_state]
    trans = _by_transition(mdp, ch_mask)
    n_sub, n_ch, n_tr = len(keep), int(np.count_nonzero(ch_mask)), int(np.count_nonzero(trans))
    it = _index_type(n_sub + 1, max(n_ch, n_tr) + 1)
    new_id = np.full(mdp.n_states, -1, dtype=it)
    new_id[keep] = np.arange(n_sub, dtype=it)
    row_starts = np.zeros(n_sub + 1, dtype=it)  # kept choices per kept state, summed
    per_state = _segment_counts(ch_mask, mdp.row_starts, np.empty(mdp.n_states, dtype=it))
    np.cumsum(per_state[keep], out=row_starts[1:])
    del per_state
    indptr = np.zeros(n_ch + 1, dtype=it)  # transitions per kept choice, summed
    per_choice = _segment_counts(trans, mdp.indptr, np.empty(mdp.n_choices, dtype=it))
    np.cumsum(per_choice[ch_mask], out=indptr[1:])
    del per_choice
    succ = np.empty(n_tr, dtype=it)  # the kept successors, renumbered block by block
    pos = 0
    for a in range(0, len(mdp.succ), _BLOCK):
        part = new_id[mdp.succ[a:a + _BLOCK][trans[a:a + _BLOCK]]]
        succ[pos:pos + len(part)] = part
        pos += len(part)
    # (graph work only: its "probabilities" are unit weights, not distributions)
    sub = MDP.from_trusted_arrays(row_starts, indptr, succ, unit_weights(n_tr),
                                  np.zeros(n_ch, dtype=np.int32), ("a",))
    return sub, keep


def prob0e(mdp: MDP, target: np.ndarray) -> np.ndarray:
    """States from which some scheduler reaches *target* with probability 0 (Pmin = 0).

    The complement of the states forced to reach *target*: a state is forced
    if it is a target or every one of its choices has a forced successor. Found
    backwards from the targets, one frontier at a time: only the transitions into
    the newly forced states are looked at, so the whole search costs one pass over
    the transitions however deep the model is.
    """
    n = mdp.n_states
    forced = _as_mask(target, n).copy()
    unhit = np.diff(mdp.row_starts).astype(np.int64)      # choices without a forced successor
    hit = np.zeros(mdp.n_choices, dtype=bool)
    by_succ = np.argsort(mdp.succ, kind="stable")         # transitions grouped by the state entered
    into = np.searchsorted(mdp.succ[by_succ], np.arange(n + 1))
    t_choice = mdp.transition_source
    frontier = np.flatnonzero(forced)
    while len(frontier):
        idx = by_succ[concat_ranges(into[frontier], into[frontier + 1] - into[frontier])]
        ch = t_choice[idx]
        ch = np.unique(ch[~hit[ch]])
        hit[ch] = True
        cand, dec = np.unique(mdp.choice_state[ch], return_counts=True)
        unhit[cand] -= dec
        frontier = cand[(unhit[cand] == 0) & ~forced[cand]]
        forced[frontier] = True
    return ~forced


def prob1a(mdp: MDP, target: np.ndarray) -> np.ndarray:
    """States from which every scheduler reaches *target* with probability 1 (Pmin = 1).

    A scheduler misses *target* with positive probability iff it can reach,
    avoiding *target*, a state of :func:`prob0e`; the rest is Prob1A.
    """
    target = _as_mask(target, mdp.n_states)
    return _prob1a_from(mdp, target, prob0e(mdp, target))


def _prob1a_from(mdp: MDP, target: np.ndarray, p0e: np.ndarray) -> np.ndarray:
    """:func:`prob1a` given :func:`prob0e` of the same target (*p0e*): the states that
    cannot reach *p0e* without passing *target*, and the targets."""
    return ~can_reach(mdp, p0e, restrict=~target) | target


def prob01(mdp: MDP, target: np.ndarray, *, minimize: bool = False
           ) -> tuple[np.ndarray, np.ndarray]:
    """``(prob0, prob1)``: the states where the optimal probability of reaching *target*
    is exactly 0 and exactly 1.

    For the maximum these are :func:`prob0a` and :func:`prob1e` (the backward search of
    prob0a is the first round of prob1e's fixpoint, done once); for the minimum
    :func:`prob0e` and :func:`prob1a` (prob1a from that prob0e). A Markov chain (one
    choice per state) has one answer for both: prob0 the states that cannot reach
    *target*, prob1 those that cannot reach prob0 without passing *target*.

    Examples
    --------
    >>> from ltlmdp.mdp import MDPBuilder
    >>> b = MDPBuilder(); _ = b.add_states(3)
    >>> b.add_choice(0, "a", {1: 1.0}); b.add_choice(0, "b", {2: 1.0})
    >>> b.add_choice(1, "x", {1: 1.0}); b.add_choice(2, "x", {2: 1.0})
    >>> m = b.build(); goal = np.array([False, True, False])
    >>> [x.tolist() for x in prob01(m, goal)]
    [[False, False, True], [True, True, False]]
    >>> [x.tolist() for x in prob01(m, goal, minimize=True)]
    [[True, False, True], [False, True, False]]
    """
    target = _as_mask(target, mdp.n_states)
    if mdp.n_choices == mdp.n_states:      # a Markov chain: minimum and maximum agree
        p0 = ~can_reach(mdp, target)
        return p0, _prob1a_from(mdp, target, p0)
    if minimize:
        p0 = prob0e(mdp, target)
        return p0, _prob1a_from(mdp, target, p0)
    reach = can_reach(mdp, target)
    return ~reach, _prob1e_from(mdp, target, reach)


def group_argmin(key: np.ndarray, group: np.ndarray, n_groups: int,
                 allowed: np.ndarray | None = None) -> np.ndarray:
    """For each group, the index of its allowed element with the smallest key (ties: lowest index).

    Groups without an allowed element get ``-1``.
    """
    if n_groups and len(key) and _contiguous(group, n_groups):
        return _segment_argmin(key, group, n_groups, allowed)
    idx = np.arange(len(key))
    if allowed is not None:
        idx = idx[np.asarray(allowed, dtype=bool)]
    out = np.full(n_groups, -1, dtype=np.int64)
    if len(idx) == 0:
        return out
    order = np.lexsort((idx, key[idx], group[idx]))
    sel = idx[order]
    g = group[sel]
    first = np.ones(len(sel), dtype=bool)
    first[1:] = g[1:] != g[:-1]
    out[g[first]] = sel[first]
    return out


def _contiguous(group: np.ndarray, n_groups: int) -> bool:
    """Whether *group* is non-decreasing and takes every value 0..n_groups-1 (choice rows by state)."""
    if not (group[0] == 0 and group[-1] == n_groups - 1):
        return False
    step = np.diff(group)
    return bool(np.all(step >= 0) and np.all(step <= 1))


def _segment_argmin(key: np.ndarray, group: np.ndarray, n_groups: int,
                    allowed: np.ndarray | None) -> np.ndarray:
    """:func:`group_argmin` for contiguous non-empty groups, by segment reductions (no sort)."""
    starts = np.flatnonzero(np.diff(group, prepend=-1))
    ok = np.ones(len(key), dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
    if key.dtype.kind == "f":
        ok = ok & ~np.isnan(key)
        masked = np.where(ok, key, np.inf)
    else:  # an integer key stays in its own type (a float copy per choice costs 8 bytes each)
        masked = np.where(ok, key, np.iinfo(key.dtype).max)  # (ties with it: only ok counts)
    mins = np.minimum.reduceat(masked, starts)
    cand = ok & (masked == mins[group])
    del masked
    big = len(key)
    pos = np.arange(big, dtype=np.int32 if big < 2 ** 31 - 1 else np.int64)
    first = np.minimum.reduceat(np.where(cand, pos, big), starts)
    return np.where(first < big, first, -1).astype(np.int64)
