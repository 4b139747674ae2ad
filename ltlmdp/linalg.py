"""Sparse linear solves shared by the checker and the solvers.

The systems here are ``(I - P) x = b`` for a substochastic ``P`` (policy
evaluation: reachability in a Markov chain, or a discounted value with ``P``
scaled by gamma). A sparse LU is exact up to floating point and fast when the
matrix has a small bandwidth (grids, chains), but on graphs with random
long-range edges its fill-in explodes (a 19k-state random chain: 28 s and
10^7 factor entries, against 0.02 s for BiCGSTAB). :func:`choose_method`
decides from the bandwidth after reverse Cuthill-McKee ordering, and
:func:`solve` falls back to the LU whenever the iterative answer does not meet
its residual test. Callers that need soundness certify the answer themselves
(e.g. :func:`absorbing_bounds`).
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = [
    "DIRECT_MIN_STATES", "DIRECT_FILL_BUDGET", "rcm_bandwidth", "choose_method", "solve",
    "absorbing_bounds", "solve_absorbing",
]

log = logging.getLogger(__name__)

#: "auto" always uses the sparse LU up to this many unknowns
DIRECT_MIN_STATES = 5000
#: "auto" uses the LU while unknowns x bandwidth (a bound on its fill) stays below this
DIRECT_FILL_BUDGET = 20_000_000
#: ... and whenever the bandwidth is at most this x sqrt(unknowns): grid-like (planar)
#: structure, where the LU's fill stays near-linear (the 300x300 gridworld product:
#: 234k unknowns, 4.2M factor entries, 1 s), while BiCGSTAB may need thousands of
#: iterations or diverge (the 500x500 grid's induced chain: 229k transient states,
#: residual 7.6e28 after 650 s before this rule)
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
    bw = rcm_bandwidth(a)
    planar = bw <= PLANAR_BANDWIDTH_FACTOR * np.sqrt(n)
    chosen = "direct" if n * bw <= DIRECT_FILL_BUDGET or planar else "iterative"
    log.debug("%d unknowns, bandwidth %d after RCM: %s solve", n, bw, chosen)
    return chosen


def _direct(a, b: np.ndarray) -> np.ndarray:
    lu = spla.splu(sp.csc_matrix(a))
    x = lu.solve(b)
    return x + lu.solve(b - a @ x)  # one step of iterative refinement


def solve(a: sp.sparray | sp.spmatrix, b: np.ndarray, *, method: str = "auto",
          x0: np.ndarray | None = None, rtol: float = RESIDUAL_TOL) -> tuple[np.ndarray, str]:
    """Solve ``a x = b``; returns ``(x, method used)``.

    ``"iterative"`` runs BiCGSTAB, then GMRES (warm-started from *x0*), and
    accepts an answer when ``||b - a x||_inf <= rtol * max(1, ||b||_inf) *
    max(1, sqrt(n) / 100)``; otherwise (at once when the residual grows 1000-fold,
    or a restart ends above the starting residual), and for ``"direct"``, a sparse LU
    with one refinement step is used.

    Raises
    ------
    RuntimeError
        From the LU when *a* is singular.
    """
    b = np.asarray(b, dtype=np.float64)
    if len(b) == 0:
        return np.zeros(0), "direct"
    method = choose_method(a, method)
    if method == "iterative":
        # rounding in the residual itself grows about like sqrt(n)
        target = rtol * max(1.0, float(np.max(np.abs(b)))) * max(1.0, np.sqrt(len(b)) / 100.0)
        x = x0
        start = float(np.max(np.abs(b - a @ x0), initial=0.0)) if x0 is not None else float(
            np.max(np.abs(b), initial=0.0))
        for attempt in range(4):  # BiCGSTAB, then GMRES restarts from its iterate
            if attempt < 2:
                x, _info = spla.bicgstab(a, b, x0=x, rtol=0.1 * rtol, atol=0.0, maxiter=2000)
            else:
                x, _info = spla.gmres(a, b, x0=x, rtol=0.1 * rtol, atol=0.0, restart=50, maxiter=20)
            res = float(np.max(np.abs(b - a @ x), initial=0.0))
            if np.isfinite(res) and res <= target:
                return x, "iterative"
            # clearly diverging, or a restart that did not help: give up on iterating
            if not np.isfinite(res) or res > 1e3 * start or (attempt and res > start):
                break
        log.info("BiCGSTAB stalled (residual %.3g); falling back to the sparse LU", res)
    return _direct(a, b), "direct"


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
