"""Sparse linear solves shared by the checker and the solvers.

The systems here are ``(I - P) x = b`` for a substochastic ``P`` (policy
evaluation: reachability in a Markov chain, or a discounted value with ``P``
scaled by gamma). A sparse LU is exact up to floating point and fast when the
matrix has a small bandwidth (grids, chains), but on graphs with random
long-range edges its fill-in explodes, where BiCGSTAB converges in a few dozen
iterations (the measurements behind the rules below are in ``docs/benchmarks.md``,
"Design measurements"). :func:`choose_method`
decides from the bandwidth after reverse Cuthill-McKee ordering (the LU goes
block by block, :class:`BlockLU`, when the matrix falls apart into small strongly
connected components, and is one triangular substitution,
:class:`TriangularSolver`, whatever the method, when the matrix has no cycle), and
:func:`solve` falls back to the LU whenever the iterative answer does not meet
its residual test. Callers that need soundness certify the answer themselves
(e.g. :func:`absorbing_bounds`).
"""

from __future__ import annotations

import logging
import time

import numpy as np
import scipy.sparse as sp

__all__ = [
    "DIRECT_MIN_STATES", "DIRECT_FILL_BUDGET", "rcm_bandwidth", "choose_method", "solve",
    "solve_with_error", "absorbing_bounds", "solve_absorbing",
]

log = logging.getLogger(__name__)

#: "auto" always uses the sparse LU up to this many unknowns
DIRECT_MIN_STATES = 5000
#: "auto" uses the LU while unknowns x bandwidth (a bound on its fill) stays below this
DIRECT_FILL_BUDGET = 20_000_000
#: ... and whenever the bandwidth is at most this x sqrt(unknowns): grid-like (planar)
#: structure, where the LU's fill stays near-linear, while BiCGSTAB may need thousands
#: of iterations or diverge (the grid worlds' induced chains)
PLANAR_BANDWIDTH_FACTOR = 8.0
#: relative residual an iterative answer must reach before it is accepted (double
#: precision floors BiCGSTAB's residual near 1e-13 on 10^4 unknowns)
RESIDUAL_TOL = 1e-11


def rcm_bandwidth(a: sp.sparray | sp.spmatrix) -> int:
    """Bandwidth of the square matrix *a* after reverse Cuthill-McKee ordering."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    n = a.shape[0]
    if n == 0:
        return 0
    pattern = sp.csr_matrix(a, dtype=np.float64, copy=True)
    pattern.data[:] = 1.0
    sym = sp.csr_matrix(pattern + pattern.T)
    perm = reverse_cuthill_mckee(sym, symmetric_mode=True)
    inv = np.empty_like(perm)
    inv[perm] = np.arange(n, dtype=perm.dtype)
    c = sym.tocoo()
    return int(np.max(np.abs(inv[c.row].astype(np.int64) - inv[c.col]), initial=0))


def choose_method(a: sp.sparray | sp.spmatrix, method: str = "auto") -> str:
    """``"direct"`` or ``"iterative"`` for the matrix *a* (``method`` other than "auto" is kept)."""
    if method != "auto":
        return method
    n = a.shape[0]
    if n <= DIRECT_MIN_STATES:
        return "direct"
    if _small_components(_topological_components(a)):
        # small strongly connected components only: one LU in their topological order
        # (TopologicalLU), or a substitution when there is no cycle, whatever the
        # bandwidth (so the RCM ordering, costly on large chains, is not computed)
        return "direct"
    bw = rcm_bandwidth(a)
    planar = bw <= PLANAR_BANDWIDTH_FACTOR * np.sqrt(n)
    chosen = "direct" if n * bw <= DIRECT_FILL_BUDGET or planar else "iterative"
    log.debug("%d unknowns, bandwidth %d after RCM: %s solve", n, bw, chosen)
    return chosen


def _direct(a, b: np.ndarray) -> np.ndarray:
    return _direct_lu(a, b)[0]


def _direct_lu(a, b: np.ndarray, lu=None):
    """Sparse LU solve with one step of iterative refinement; returns ``(x, lu)``.

    The LU is :func:`_factor`'s (or *lu*, already made of *a*): a triangular solve
    when the matrix has no cycle, block by block (:class:`BlockLU`) when it falls
    apart into strongly connected components that are small against it, else one
    SuperLU.
    """
    lu = _factor(a) if lu is None else lu
    x = lu.solve(b)
    return x + lu.solve(b - a @ x), lu


#: :func:`_direct_lu` factors block by block from this many unknowns on ...
BLOCK_MIN_STATES = 20_000
#: ... when no strongly connected component holds more than this share of them
BLOCK_MAX_SCC_SHARE = 0.5
#: unknowns per block of a :class:`BlockLU` (whole components; a larger one is a block alone)
BLOCK_SIZE = 50_000
#: a matrix whose strongly connected components all have at most this many unknowns is
#: factored whole in topological order (:class:`TopologicalLU`) instead of block by block
TOPOLOGICAL_MAX_COMPONENT = 1_000


def _factor(a):
    """A :class:`TriangularSolver` of *a* when it has no cycle, a :class:`TopologicalLU`
    when its components are all small, a :class:`BlockLU` when they are small against
    it, else SuperLU's LU."""
    import scipy.sparse.linalg as spla  # loaded when first needed (start-up)

    n = a.shape[0]
    comps = _topological_components(a) if n >= min(TRIANGULAR_MIN_STATES, BLOCK_MIN_STATES) else None
    tri = _triangular(a, comps)
    if tri is not None:
        return tri
    if n >= BLOCK_MIN_STATES:
        _release_freed()   # (the last factors, freed by now)
        topo = _topological_order(comps)
        if topo is not None:
            del comps   # (its copy of the matrix is not needed by the factorization)
            lu = TopologicalLU(a, topo)
        else:
            blocks = _block_order(a, comps)
            lu = BlockLU(a, *blocks) if blocks is not None else spla.splu(sp.csc_matrix(a))
        _release_freed()
        return lu
    return spla.splu(sp.csc_matrix(a))


def _release_freed() -> None:
    """Hand the C heap's free pages back to the operating system (glibc's ``malloc_trim``).

    SuperLU's workspace is freed when a factorization ends, but it lies among many
    smaller blocks on the C heap, which glibc does not shrink by itself: without this,
    each policy-iteration step on a large product kept the freed workspace of its
    factorization in the process. Does nothing where there is no glibc.
    """
    global _TRIM
    if _TRIM is None:
        import ctypes
        import ctypes.util

        try:
            _TRIM = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
        except (OSError, AttributeError):
            _TRIM = False
    if _TRIM:
        _TRIM(0)


_TRIM = None


#: from this many unknowns on, a matrix without cycles is solved as a triangular system
TRIANGULAR_MIN_STATES = DIRECT_MIN_STATES


def _triangular_ok() -> bool:
    """Whether scipy's ``spsolve_triangular`` runs in compiled code (SuperLU's ``gstrs``,
    scipy 1.14 on; before, a Python loop over the rows)."""
    import scipy

    try:
        major, minor = (int(p) for p in scipy.__version__.split(".")[:2])
    except ValueError:
        return False
    return (major, minor) >= (1, 14)


def _topological_components(a) -> tuple[sp.csr_array, int, np.ndarray | None]:
    """``(pattern, n_comp, lab)``: *a* as CSR, the number of its strongly connected
    components and their labels, numbered so that an entry ``a[i, j]`` between two
    components has ``lab[i] > lab[j]`` (sinks first, as scipy numbers them; checked,
    not assumed: ``lab`` is None when that order does not hold)."""
    from scipy.sparse import csgraph

    n = a.shape[0]
    pattern = sp.csr_array(a)
    n_comp, lab = csgraph.connected_components(pattern, directed=True, connection="strong")
    rows = np.repeat(np.arange(n, dtype=lab.dtype), np.diff(pattern.indptr))
    if np.any(lab[rows] < lab[pattern.indices]):
        return pattern, n_comp, None
    return pattern, n_comp, lab


def _triangular(a, comps=None) -> "TriangularSolver | None":
    """A :class:`TriangularSolver` of *a* when its graph has no cycle (every strongly
    connected component is a single unknown) and its diagonal has no zero, else None;
    *comps* is :func:`_topological_components` of *a* when the caller has it.

    Policy evaluation on nearly deterministic products meets such chains (csma.4-2:
    447,525 unknowns, all components single): the system is triangular in a
    topological order and one substitution solves it, with no fill and no iteration.
    """
    n = a.shape[0]
    if n < TRIANGULAR_MIN_STATES or not _triangular_ok():
        return None
    pattern, n_comp, lab = _topological_components(a) if comps is None else comps
    # in the order of the labels the matrix is lower triangular
    if n_comp != n or lab is None or np.any(pattern.diagonal() == 0):
        return None
    return TriangularSolver(pattern, np.argsort(lab, kind="stable"))


def _permuted(a, order: np.ndarray, fmt: str):
    """``a[order][:, order]`` as CSR (*fmt* ``"csr"``) or CSC (``"csc"``) with one copy:
    the rows (columns) gathered in *order*, the other indices renamed to their rank in
    it and sorted."""
    m = sp.csr_array(a)[order] if fmt == "csr" else sp.csc_matrix(a)[:, order]
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order), dtype=order.dtype)
    m.indices = rank[m.indices].astype(m.indices.dtype)
    del rank
    m.has_sorted_indices = False
    m.sort_indices()
    return m


class _Reordered:
    """A solver of ``a x = b`` that works on the unknowns of *a* in *order*:
    ``solve(b)`` (all the callers use of SuperLU's factor object) permutes *b*, calls
    ``_solve_ordered`` and puts the answer back in the matrix's own order."""

    def __init__(self, a, order: np.ndarray) -> None:
        self.shape = a.shape
        self.order = order

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``a^{-1} b``."""
        y = self._solve_ordered(np.asarray(b, dtype=np.float64)[self.order])
        out = np.empty_like(y)
        out[self.order] = y
        return out

    def _solve_ordered(self, bp: np.ndarray) -> np.ndarray:   # pragma: no cover
        raise NotImplementedError


class TriangularSolver(_Reordered):
    """Forward substitution for a square matrix that is lower triangular once its unknowns
    are put in *order*; ``solve(b)`` is all the callers use of SuperLU's factor object.

    It keeps one permuted copy of the matrix (no factor, no workspace), its rows divided
    by their diagonal entries and the diagonal set to exactly 1, so that scipy's solve
    neither scales nor copies it (``overwrite_A``: what it may change, the diagonal
    and the order of the entries, is already as it would make it).
    """

    def __init__(self, a, order: np.ndarray) -> None:
        super().__init__(a, order)
        lower = _permuted(a, order, "csr")
        self._inv_diag = 1.0 / lower.diagonal()
        lower.data *= np.repeat(self._inv_diag, np.diff(lower.indptr))
        lower.setdiag(1.0)   # (exactly; the entries are there, so in place)
        self._lower = lower.tocsc()   # (scipy's CSR path would zero the diagonal in place)

    def _solve_ordered(self, bp: np.ndarray) -> np.ndarray:
        import scipy.sparse.linalg as spla

        return spla.spsolve_triangular(self._lower, bp * self._inv_diag, lower=True,
                                       unit_diagonal=True, overwrite_A=True)


def _block_order(a, comps=None) -> tuple[np.ndarray, np.ndarray] | None:
    """``(order, cuts)`` for :class:`BlockLU`, or None when *a* is (nearly) one component;
    *comps* is :func:`_topological_components` of *a* when the caller has it.

    ``order`` lists the unknowns so that every entry ``a[i, j]`` of two different
    strongly connected components has ``j`` after ``i`` (a block upper-triangular
    permutation); ``cuts`` splits it into blocks of whole components of about
    :data:`BLOCK_SIZE` unknowns.
    """
    n = a.shape[0]
    _, n_comp, lab = _topological_components(a) if comps is None else comps
    if n_comp < 2 or lab is None or np.bincount(lab).max() > BLOCK_MAX_SCC_SHARE * n:
        return None
    order = np.argsort(-lab, kind="stable")
    sizes = np.bincount(lab)[::-1]          # component sizes along *order*
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    # a block starts at the first component that reaches the next multiple of BLOCK_SIZE
    first = np.concatenate(([True], starts[1:] // BLOCK_SIZE > starts[:-1] // BLOCK_SIZE))
    cuts = np.append(starts[first], n)
    return order, cuts


def _small_components(comps) -> bool:
    """Whether the matrix of *comps* (:func:`_topological_components`) has several strongly
    connected components, in a checked topological numbering, none of more than
    :data:`TOPOLOGICAL_MAX_COMPONENT` unknowns."""
    if comps is None:
        return False
    _, n_comp, lab = comps
    return n_comp >= 2 and lab is not None and np.bincount(lab).max() <= TOPOLOGICAL_MAX_COMPONENT


def _topological_order(comps) -> np.ndarray | None:
    """The unknowns in topological order of their components (entries between two
    components above the diagonal) when :func:`_small_components`, else None."""
    return np.argsort(-comps[2], kind="stable") if _small_components(comps) else None


class TopologicalLU(_Reordered):
    """One LU of a matrix whose strongly connected components are all small, with its
    unknowns in topological order of the components (*order*).

    In that order the matrix is block upper triangular, one diagonal block per
    component. SuperLU factors it in that very order (no column reordering) with
    diagonal pivots (partial pivoting only where a diagonal entry is zero), so L stays
    inside the diagonal blocks, and U's fill between components stays in the rows of
    a component that already has an entry in that column. With a panel of one column and
    no relaxed supernodes its working memory is a few vectors of the matrix's size,
    not the dense panels of the default settings, and it is faster and smaller than
    factoring block by block (:class:`BlockLU`) on chains of many small components.
    The policy matrices ``I - P`` of reachability and of discounted
    values are nonsingular M-matrices, whose LU needs no pivoting. ``solve(b)`` is all
    the callers use of SuperLU's factor object.
    """

    def __init__(self, a, order: np.ndarray) -> None:
        import scipy.sparse.linalg as spla

        super().__init__(a, order)
        self._lu = spla.splu(_permuted(a, order, "csc"), permc_spec="NATURAL", diag_pivot_thresh=0.0, relax=1,
                             panel_size=1, options={"SymmetricMode": True})

    def _solve_ordered(self, bp: np.ndarray) -> np.ndarray:
        return self._lu.solve(bp)


class BlockLU(_Reordered):
    """LU factors of a block upper-triangular permutation of a square matrix.

    With the unknowns in *order* (strongly connected components in topological order)
    the matrix is block upper triangular, so ``a x = b`` is solved one block of
    :data:`BLOCK_SIZE` unknowns at a time, last block first, each with SuperLU's LU of
    its diagonal block and the right-hand side less what the later blocks contribute.
    No fill crosses a block, and SuperLU's workspace (a few hundred bytes per unknown
    of the matrix it factors) is that of one block, not of the whole matrix.
    ``solve(b)`` is all the callers use of SuperLU's factor object.
    """

    def __init__(self, a, order: np.ndarray, cuts: np.ndarray) -> None:
        import scipy.sparse.linalg as spla

        super().__init__(a, order)
        self.cuts = cuts
        ap = _permuted(a, order, "csr")
        self._rows = []
        self._lus = []
        for lo, hi in zip(cuts[:-1].tolist(), cuts[1:].tolist()):
            rows = ap[lo:hi]
            self._rows.append(rows)
            self._lus.append(spla.splu(sp.csc_matrix(rows[:, lo:hi])))

    def _solve_ordered(self, bp: np.ndarray) -> np.ndarray:
        x = np.zeros(len(bp))
        cuts = self.cuts
        for i in range(len(self._lus) - 1, -1, -1):
            lo, hi = int(cuts[i]), int(cuts[i + 1])
            # x is 0 on this block and the earlier ones: rows @ x is the later blocks' part
            x[lo:hi] = self._lus[i].solve(bp[lo:hi] - self._rows[i] @ x)
        return x


def _iterate(a, b: np.ndarray, x0: np.ndarray | None, target: float, inner_rtol: float
             ) -> tuple[np.ndarray | None, float]:
    """BiCGSTAB twice, then GMRES restarts, each from the last iterate, until
    ``||b - a x||_inf <= target``; returns ``(x, residual)`` or ``(None, residual)`` when it
    gives up (at once when the residual grows 1000-fold, or a restart ends above the
    starting residual)."""
    import scipy.sparse.linalg as spla

    x = x0
    start = float(np.max(np.abs(b - a @ x0), initial=0.0)) if x0 is not None else float(
        np.max(np.abs(b), initial=0.0))
    res = start
    for attempt in range(4):
        if attempt < 2:
            x, _info = spla.bicgstab(a, b, x0=x, rtol=inner_rtol, atol=0.0, maxiter=2000)
        else:
            x, _info = spla.gmres(a, b, x0=x, rtol=inner_rtol, atol=0.0, restart=50, maxiter=20)
        res = float(np.max(np.abs(b - a @ x), initial=0.0))
        if np.isfinite(res) and res <= target:
            return x, res
        # clearly diverging, or a restart that did not help: give up on iterating
        if not np.isfinite(res) or res > 1e3 * start or (attempt and res > start):
            break
    return None, res


def solve(a: sp.sparray | sp.spmatrix, b: np.ndarray, *, method: str = "auto",
          x0: np.ndarray | None = None, rtol: float = RESIDUAL_TOL, atol: float | None = None,
          inner_rtol: float | None = None, timings: dict | None = None,
          factors: dict | None = None) -> tuple[np.ndarray, str]:
    """Solve ``a x = b``; returns ``(x, method used)``.

    ``"iterative"`` runs BiCGSTAB, then GMRES (warm-started from *x0*, each with
    relative tolerance *inner_rtol*, default ``rtol / 10``), and accepts an answer
    when ``||b - a x||_inf`` is at most *atol*, or without it ``rtol *
    max(1, ||b||_inf) * max(1, sqrt(n) / 100)``; otherwise (at once when the residual
    grows 1000-fold, or a restart ends above the starting residual), and for
    ``"direct"``, a sparse LU with one refinement step is used. With *timings* (a
    dict) the seconds spent iterating and in the LU are added under ``"iterative"``
    and ``"direct"``. With *factors* (a dict) the LU is kept in it under ``"lu"`` (None
    when the iteration's answer was accepted): an object whose ``solve(b)`` solves
    with *a* again.

    Raises
    ------
    RuntimeError
        From the LU when *a* is singular.
    """
    x, used, lu = _solve(a, b, method, x0, rtol, atol, inner_rtol, timings)
    if factors is not None:
        factors["lu"] = lu
    return x, used


def _solve(a, b, method, x0, rtol, atol, inner_rtol, timings):
    """:func:`solve`, also returning the LU (None when the iteration was accepted)."""
    b = np.asarray(b, dtype=np.float64)
    if len(b) == 0:
        return np.zeros(0), "direct", None
    method = choose_method(a, method)
    tri = _triangular(a) if method == "iterative" else None
    if tri is not None:
        method = "direct"   # no cycle: one substitution, no fill, no iteration
    if method == "iterative":
        # rounding in the residual itself grows about like sqrt(n)
        target = atol if atol is not None else (
            rtol * max(1.0, float(np.max(np.abs(b)))) * max(1.0, np.sqrt(len(b)) / 100.0))
        t0 = time.perf_counter()
        x, res = _iterate(a, b, x0, target, 0.1 * rtol if inner_rtol is None else inner_rtol)
        if timings is not None:
            timings["iterative"] = timings.get("iterative", 0.0) + time.perf_counter() - t0
        if x is not None:
            return x, "iterative", None
        log.info("BiCGSTAB stalled (residual %.3g > %.3g); falling back to the sparse LU",
                 res, target)
    t0 = time.perf_counter()
    x, lu = _direct_lu(a, b, tri)
    if timings is not None:
        timings["direct"] = timings.get("direct", 0.0) + time.perf_counter() - t0
    return x, "direct", lu


#: a bound on the rounding of one residual entry ``b - (a x)``, per unit of
#: ``|b| + |a| |x|`` (a few units in the last place; rows have a handful of entries)
ROUNDING = 32 * np.finfo(np.float64).eps


#: the same for a residual computed in extended precision (numpy's longdouble)
ROUNDING_EXTENDED = 32 * float(np.finfo(np.longdouble).eps)
#: refinement steps with residuals in extended precision (``extended=True``)
EXTENDED_STEPS = 2


def solve_with_error(a: sp.sparray | sp.spmatrix, b: np.ndarray, *, method: str = "auto",
                     x0: np.ndarray | None = None, atol: float | None = None,
                     inner_rtol: float | None = None, timings: dict | None = None,
                     extended: bool = False, factors: dict | None = None
                     ) -> tuple[np.ndarray, np.ndarray, str]:
    """Solve ``a x = b`` for an M-matrix *a* (``a^{-1} >= 0``, e.g. ``I - gamma P``) with a
    componentwise error bound; returns ``(x, err, method used)``, ``|x - x*| <= err``.

    The exact error is ``a^{-1} r`` for the residual ``r = b - a x``; as ``a^{-1}`` is
    nonnegative, ``|x - x*| <= a^{-1} rho`` with ``rho = |fl(r)| + ROUNDING (|b| + |a||x|)``
    (the residual's own rounding). After an LU solve ``a^{-1} rho`` is one more solve
    with the same factors, taken twice for the rounding of that solve (plus ``rho``:
    ``a^{-1} >= I``); the bound is then relative to each entry's own scale, down to
    the tiny values far from any reward. After an accepted iteration it is
    ``||rho||_inf / min(a 1)`` for every entry (``a^{-1} 1 <= 1 / min(a 1)`` when the
    rows of *a* sum to at least that), or, when a row sum is not positive, the LU's
    bound. With *factors* (a dict) the LU is kept in it (key ``"lu"``) and, when
    *extended* is asked for and *x0* is given, reused instead of factoring *a* again
    (the caller vouches that *a* is the matrix it was made of, and *x0* its answer).

    With *extended* (LU only) the answer is refined by :data:`EXTENDED_STEPS` more
    steps whose residuals are computed in numpy's extended precision (longdouble,
    64-bit mantissa on x86), and the bound uses that residual: what is left is the
    rounding of ``x`` to doubles, a few units in the last place of each entry, times
    the growth through ``a^{-1}``.

    Raises
    ------
    RuntimeError
        From the LU when *a* is singular.
    """
    b = np.asarray(b, dtype=np.float64)
    if extended and factors is not None and factors.get("lu") is not None and x0 is not None:
        x, used, lu = np.asarray(x0, dtype=np.float64), "direct", factors["lu"]
    else:
        x, used, lu = _solve(a, b, "direct" if extended else method, x0, RESIDUAL_TOL, atol,
                             inner_rtol, timings)
    if factors is not None:
        factors["lu"] = lu
    if len(b) == 0:
        return x, np.zeros(0), used
    a_abs = abs(sp.csr_array(a))
    if extended:
        t0 = time.perf_counter()
        a_ext = sp.csr_array(a).astype(np.longdouble)
        b_ext = b.astype(np.longdouble)
        for _ in range(EXTENDED_STEPS):
            r_ext = b_ext - a_ext @ x.astype(np.longdouble)
            x = x + lu.solve(r_ext.astype(np.float64))
        r_ext = b_ext - a_ext @ x.astype(np.longdouble)
        rho = (np.abs(r_ext).astype(np.float64) * (1 + 1e-15)
               + ROUNDING_EXTENDED * (np.abs(b) + a_abs @ np.abs(x)))
        if timings is not None:
            timings["direct"] = timings.get("direct", 0.0) + time.perf_counter() - t0
    else:
        rho = np.abs(b - a @ x) + ROUNDING * (np.abs(b) + a_abs @ np.abs(x))
    row_min = float(np.min(a @ np.ones(len(b))))
    if lu is None:
        if row_min > 0:
            return x, np.full(len(b), float(np.max(rho)) / row_min), used
        lu = _factor(a)
    z = lu.solve(rho)
    bound = 2.0 * np.maximum(z, 0.0)
    # The LU solve is accurate relative to the largest entry of a^{-1} rho, not to each
    # entry (pivoting cancels), so the bound is verified: a^{-1} >= 0, hence
    # a y >= rho implies y >= a^{-1} rho. Where that fails, a floor of the rounding times
    # the condition number times ||z||_inf is added (consensus products: entries of
    # 1e-29 against 1e-12; unverified, the bare bound made PI chase noise for 900
    # evaluations), and past that the normwise bound ||rho||_inf / min(a 1).
    # (in extended precision when rho is: the check's own rounding must stay below it)
    nnz_row = int(np.max(np.diff(a_abs.indptr), initial=1))
    wide = np.longdouble if extended else np.float64
    fl = max(ROUNDING_EXTENDED if extended else ROUNDING, (nnz_row + 2) * float(np.finfo(wide).eps))
    a_chk = a_ext if extended else sp.csr_array(a)
    a_chk_abs = abs(a_ext) if extended else a_abs

    def verified(y: np.ndarray) -> bool:
        yw = y.astype(wide)
        return bool(np.all(a_chk @ yw - fl * (a_chk_abs @ yw) >= rho))

    # (rho itself is added after the check: a^{-1} >= I, but a rho can be negative
    # where rho grows from one entry to the next)
    if verified(bound):
        return x, bound + rho, used
    inv_norm = 1.0 / row_min if row_min > 0 else float(np.max(np.abs(lu.solve(np.ones(len(b))))))
    a_norm = float(np.max(a_abs @ np.ones(len(b))))
    bound = bound + ROUNDING * a_norm * inv_norm * float(np.max(np.abs(z)))
    if verified(bound) or row_min <= 0:
        return x, bound + rho, used
    return x, np.maximum(bound, float(np.max(rho)) / row_min) + rho, used


def absorbing_bounds(p: sp.sparray | sp.spmatrix, b: np.ndarray, x: np.ndarray, *,
                     slack: float = 1e-14, max_delta: float = 1e-9) -> float | None:
    """Smallest ``δ = 10^-k <= max_delta`` with ``x - δ <= x* <= x + δ``, or None.

    ``x*`` is the unique solution of ``x = b + p x`` when every state of the
    transient part *p* leaves it with probability one (so ``I - p`` is
    invertible and the fixpoint is unique): a vector ``l`` with
    ``l <= b + p l`` is below it and ``u >= b + p u`` above it. The test runs
    in floating point with *slack*; the bound is sound up to that slack.
    """
    for k in range(15, 0, -1):
        delta = 10.0 ** -k
        if delta > max_delta:
            break
        lo = x - delta
        hi = x + delta
        if np.all(b + p @ lo >= lo - slack) and np.all(b + p @ hi <= hi + slack):
            return delta
    return None


def solve_absorbing(p: sp.sparray | sp.spmatrix, b: np.ndarray, *,
                    method: str = "auto") -> tuple[np.ndarray, float]:
    """``x = (I - p)^{-1} b`` for a transient part *p*, with a certified error ``δ``.

    Uses :func:`solve` and, if its answer cannot be certified within 1e-9 by
    :func:`absorbing_bounds`, the sparse LU. Returns ``(x, δ)``; ``δ`` is
    ``nan`` when even the LU's answer does not pass the check (reported, not hidden).
    """
    k = p.shape[0]
    a = sp.identity(k, format="csc") - sp.csc_matrix(p)
    x, used = solve(a, b, method=method)
    delta = absorbing_bounds(p, b, x)
    if delta is None and used == "iterative":
        x = _direct(a, b)
        delta = absorbing_bounds(p, b, x)
    return x, (float("nan") if delta is None else delta)
