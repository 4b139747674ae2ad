"""Exact rational solutions of the linear systems of reachability and expected rewards.

Floating point cannot decide every system: on a chain whose expected time to leave is
2^100 steps (QComp's haddad-monmege) no float vector is a provable pre-fixpoint near
the answer, and :mod:`checker.reach` can only report wide bounds. This module solves
such systems exactly, from the model as read: every float64 probability (and
constant) is taken as the rational number it is (``Fraction(float)``, a dyadic
rational), and the answer is a :class:`~fractions.Fraction` per unknown, from which
:func:`float_bounds` gives the nearest float and the floats just below and above it.

:func:`solve_exact`
    ``(I - P) x = b`` for a square substochastic ``P`` (a policy's matrix among the
    unknowns) whose every state leaves the unknowns with probability 1 (so ``I - P``
    is nonsingular; a singular system is a :class:`~ltlmdp.errors.SolverError`);
    with ``diag`` (each row's exact probability sum ``D``) ``(D - P) x = b``, the rows
    normalised, as :mod:`checker.reach` reads a model.
:func:`policy_iteration_exact`
    ``x = opt_c (b_c + P_c x)`` over the rows of each state (the maximum or the
    minimum), by policy iteration in exact arithmetic from a given policy: evaluate
    exactly, switch a state to its best row only on a strict improvement, stop when
    none is left. From a proper policy every policy it visits is proper (for the
    maximum too: a strict improvement cannot close a set without exit), and its last
    policy is optimal with its exact values.

The elimination is sparse Gaussian elimination on integer rows: each row of
``I - P`` with its constant, scaled to integers, is eliminated by cross-multiplication
and divided by the greatest common divisor of its entries (so each row is the
primitive multiple of the fraction-free elimination's row, and its entries are bounded
by minors of the matrix, as in Bareiss's algorithm), the unknowns in minimum-degree
order (the fewest products of remaining predecessors and successors first: a chain is
eliminated from its ends without fill), then back substitution in rationals.

Cost is bounded by :class:`ExactLimits` (unknowns, entries created by the elimination,
bits of one integer, and a total of bit-operations): past any of them the solve stops
with :class:`ExactLimitError` naming the limit, never a hang or an unbounded
allocation. These solvers are the capped slow path: their loops run over unknowns and
rows in Python (big integers have no vectorised form).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import scipy.sparse as sp

from ltlmdp.errors import LimitError, SolverError

__all__ = [
    "ExactLimits",
    "ExactLimitError",
    "DEFAULT_LIMITS",
    "solve_exact",
    "policy_iteration_exact",
    "row_sums_exact",
    "float_bounds",
]


@dataclass(frozen=True)
class ExactLimits:
    """Caps on one exact solve (policy iteration: on all its evaluations together).

    Attributes
    ----------
    unknowns : the largest number of unknowns tried at all
    fill : entries the elimination may hold at once (the rows kept for back
        substitution included)
    bits : the largest integer (in bits) an entry may become
    work : a budget of bit-operations: each row update counts its entries times the
        bits of its largest entry, each evaluation of a row (policy iteration) its
        entries times the bits of the values
    """

    unknowns: int = 20_000
    fill: int = 1_000_000
    bits: int = 1_000_000
    work: float = 2e9


#: the limits :mod:`checker.reach` uses
DEFAULT_LIMITS = ExactLimits()


class ExactLimitError(LimitError):
    """An exact solve that would exceed one of its :class:`ExactLimits`."""


class _Budget:
    def __init__(self, limits: ExactLimits) -> None:
        self.limits = limits
        self.work = 0.0

    def spend(self, amount: float) -> None:
        self.work += amount
        if self.work > self.limits.work:
            raise ExactLimitError(f"the exact solve needs more than {self.limits.work:.3g} "
                                  f"bit-operations (its work limit)")


def _exact(x) -> Fraction:
    return x if isinstance(x, Fraction) else Fraction(float(x))


def row_sums_exact(indptr: np.ndarray, data: np.ndarray) -> list[Fraction]:
    """The exact sum of each segment ``data[indptr[i]:indptr[i+1]]`` of floats (each
    float taken as the rational it is)."""
    ip = np.asarray(indptr).tolist()
    vals = np.asarray(data, dtype=np.float64).tolist()
    out = []
    for lo, hi in zip(ip[:-1], ip[1:]):
        s = Fraction(0)
        for x in vals[lo:hi]:
            s += Fraction(x)
        out.append(s)
    return out


def _scaled_row(entries: dict[int, Fraction], rhs: Fraction) -> tuple[dict[int, int], int]:
    """The row ``entries`` (column -> rational) and its constant times the least common
    multiple of their denominators, divided by the gcd of the results: integers."""
    dens = [f.denominator for f in entries.values()]
    dens.append(rhs.denominator)
    m = math.lcm(*dens)
    row = {j: f.numerator * (m // f.denominator) for j, f in entries.items() if f}
    c = rhs.numerator * (m // rhs.denominator)
    g = math.gcd(c, *row.values())
    if g > 1:
        row = {j: a // g for j, a in row.items()}
        c //= g
    return row, c


def _system_rows(matrix, rows: np.ndarray, b: Sequence, diag: Sequence | None = None
                 ) -> list[tuple[dict[int, int], int]]:
    """The integer rows of ``(D - P) x = b`` for the rows *rows* of *matrix* (one per
    unknown, in order; ``D`` the diagonal of *diag* per row of *matrix*, 1 without it),
    entries summed exactly where a column repeats."""
    ip = matrix.indptr
    idx = matrix.indices.tolist()
    data = matrix.data.tolist()
    out = []
    for i, r in enumerate(np.asarray(rows).tolist()):
        acc: dict[int, Fraction] = {i: Fraction(1) if diag is None else _exact(diag[r])}
        for t in range(int(ip[r]), int(ip[r + 1])):
            j = idx[t]
            acc[j] = acc.get(j, Fraction(0)) - Fraction(data[t])
        out.append(_scaled_row(acc, _exact(b[r])))
    return out


def _cost(bits: int) -> float:
    """The work of one operation on integers of *bits* bits: 64-bit words squared
    (products and gcds of big integers are about quadratic at these sizes) plus a
    constant for the interpreter's own cost of an operation."""
    w = bits / 64.0 + 1.0
    return w * w + 30.0


def _bits(row: dict[int, int], c: int) -> int:
    return max(max((abs(a).bit_length() for a in row.values()), default=0), abs(c).bit_length())


def _eliminate(rows: list[tuple[dict[int, int], int]], limits: ExactLimits,
               budget: _Budget) -> list[Fraction]:
    """Solve the integer system *rows* (row i: ``sum_j a_ij x_j = c_i``) exactly."""
    k = len(rows)
    A = [r for r, _ in rows]
    c = [cc for _, cc in rows]
    preds: list[set[int]] = [set() for _ in range(k)]
    fill = 0
    for i, r in enumerate(A):
        fill += len(r)
        for j in r:
            if j != i:
                preds[j].add(i)
    if fill > limits.fill:
        raise ExactLimitError(f"the exact solve holds {fill:,} entries, more than its fill "
                              f"limit of {limits.fill:,}")

    def degree(s: int) -> int:
        return (len(A[s]) - 1) * len(preds[s])

    heap = [(degree(s), s) for s in range(k)]
    heapq.heapify(heap)
    done = [False] * k
    order: list[int] = []
    while heap:
        d, s = heapq.heappop(heap)
        if done[s]:
            continue
        now = degree(s)
        if now > d:
            heapq.heappush(heap, (now, s))
            continue
        done[s] = True
        order.append(s)
        row_s, c_s = A[s], c[s]
        a_ss = row_s.get(s, 0)
        if a_ss == 0:
            raise SolverError("the exact system is singular (a policy that does not leave "
                              "the unknowns with probability 1)")
        bits_s = _bits(row_s, c_s)
        for t in row_s:
            if t != s:
                preds[t].discard(s)
        for p in preds[s]:
            row_p = A[p]
            a_ps = row_p.pop(s)
            new = {j: a_ss * a for j, a in row_p.items()}
            for j, a in row_s.items():
                if j == s:
                    continue
                v = new.get(j, 0) - a_ps * a
                if v:
                    new[j] = v
                    if j != p and j not in row_p:
                        preds[j].add(p)
                        fill += 1
                else:   # (cancelled: no entry, so p is no predecessor of j)
                    new.pop(j, None)
                    if j != p:
                        preds[j].discard(p)
            cp = a_ss * c[p] - a_ps * c_s
            g = math.gcd(cp, *new.values())
            if g > 1:
                new = {j: a // g for j, a in new.items()}
                cp //= g
            A[p], c[p] = new, cp
            bits = _bits(new, cp)
            budget.spend((len(new) + len(row_s)) * _cost(max(bits, bits_s)))
            if bits > limits.bits:
                raise ExactLimitError(f"an entry of the exact elimination needs {bits:,} bits, "
                                      f"more than its limit of {limits.bits:,}")
        if fill > limits.fill:
            raise ExactLimitError(f"the exact elimination creates more than {limits.fill:,} "
                                  f"entries (its fill limit)")
        preds[s] = set()
    # back substitution, last eliminated first: row s refers only to later unknowns
    x: list[Fraction | None] = [None] * k
    for s in reversed(order):
        row_s = A[s]
        acc = Fraction(c[s])
        for j, a in row_s.items():
            if j != s:
                acc -= a * x[j]   # type: ignore[operator]
        x[s] = acc / row_s[s]
        budget.spend(len(row_s) * _cost(x[s].denominator.bit_length()))
    return x   # type: ignore[return-value]


def solve_exact(matrix: sp.sparray | sp.spmatrix, b: Sequence, *,
                limits: ExactLimits = DEFAULT_LIMITS, diag: Sequence | None = None
                ) -> list[Fraction]:
    """The exact solution of ``(I - matrix) x = b`` (``(D - matrix) x = b`` with *diag*).

    Parameters
    ----------
    matrix : square sparse matrix (k x k) of floats, each taken as the rational it is
        (entries of a repeated column are summed exactly)
    b : k constants: floats (taken exactly) or :class:`~fractions.Fraction`
    limits : :class:`ExactLimits`
    diag : k rationals (or floats) ``D``, optional: each row's exact probability sum, so
        that a model whose rows sum to ``D_i`` is solved with its rows normalised
        (``x_i = (b_i + P_i x) / D_i``)

    Returns
    -------
    list of Fraction, one per unknown

    Raises
    ------
    ExactLimitError
        When the solve would pass one of *limits* (nothing is returned then).
    SolverError
        When ``I - matrix`` is singular.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> p = sp.csr_array([[0.0, 0.5], [0.5, 0.0]])
    >>> solve_exact(p, [0.5, 0.0])
    [Fraction(2, 3), Fraction(1, 3)]
    """
    m = sp.csr_array(matrix)
    k = m.shape[0]
    if m.shape != (k, k) or len(b) != k:
        raise ValueError(f"expected a square matrix and one constant per row, got {m.shape} "
                         f"and {len(b)}")
    _check_size(k, m.nnz, limits)
    budget = _Budget(limits)
    return _eliminate(_system_rows(m, np.arange(k), b, diag), limits, budget)


def _check_size(k: int, nnz: int, limits: ExactLimits) -> None:
    if k > limits.unknowns:
        raise ExactLimitError(f"{k:,} unknowns, more than the exact solve's limit of "
                              f"{limits.unknowns:,}")
    if nnz + k > limits.fill:
        raise ExactLimitError(f"{nnz + k:,} entries, more than the exact solve's fill limit "
                              f"of {limits.fill:,}")


def policy_iteration_exact(matrix: sp.sparray | sp.spmatrix, b: Sequence, starts: np.ndarray,
                           cur: np.ndarray, *, minimize: bool,
                           limits: ExactLimits = DEFAULT_LIMITS,
                           max_iterations: int = 10_000, diag: Sequence | None = None
                           ) -> tuple[list[Fraction], np.ndarray, int]:
    """``x = opt_c (b_c + P_c x)`` exactly (``opt_c (b_c + P_c x) / D_c`` with *diag*, a
    rational per row: the rows normalised by their exact probability sums), by policy
    iteration from the policy *cur*.

    Parameters
    ----------
    matrix : sparse matrix, a row per choice and a column per unknown (rows grouped by
        unknown: the rows of unknown i are ``starts[i]`` up to ``starts[i + 1]``)
    b : a constant per row (floats taken exactly, or Fractions)
    starts : the first row of each unknown (k entries)
    cur : the row of each unknown's initial choice; every policy reached from it must
        leave the unknowns with probability 1 (true from a proper policy for the
        maximal probability; for any policy of the minimal one on the states where the
        minimum is positive; for expected rewards, the caller's condition)
    minimize : the minimum instead of the maximum
    limits : :class:`ExactLimits` (one budget for all evaluations)
    diag : a rational (or float) per row, optional (:func:`solve_exact`)

    Returns
    -------
    ``(x, policy, iterations)``: the exact values (a Fraction per unknown), the row of an
    optimal choice per unknown, and the evaluations made.

    Raises
    ------
    ExactLimitError, SolverError
        As :func:`solve_exact`; also SolverError after *max_iterations* evaluations.
    """
    m = sp.csr_array(matrix)
    n_rows, k = m.shape
    starts = np.asarray(starts, dtype=np.int64)
    if len(starts) != k or len(b) != n_rows:
        raise ValueError("expected a first row per unknown and a constant per row")
    _check_size(k, m.nnz, limits)
    budget = _Budget(limits)
    ends = np.append(starts[1:], n_rows)
    # every row as integers over one common power of two (the floats are dyadic), for the
    # exact comparison of the rows of a state: q_c * 2^E = N_c . x + B_c
    bx = [_exact(v) for v in b]
    den = math.lcm(*(f.denominator for f in bx), *(Fraction(v).denominator for v in
                                                   np.unique(m.data).tolist()))
    ip = m.indptr.tolist()
    idx = m.indices.tolist()
    nums = [int(Fraction(v) * den) for v in m.data.tolist()]
    consts = [int(f * den) for f in bx]
    cur = np.asarray(cur, dtype=np.int64).copy()
    owner = np.repeat(np.arange(k), ends - starts).tolist()
    dx = None if diag is None else [_exact(d) for d in diag]
    for iterations in range(1, max_iterations + 1):
        x = _eliminate(_system_rows(m, cur, bx, dx), limits, budget)
        # the values over their common denominator D: X_j = x_j * D
        d = math.lcm(*(f.denominator for f in x)) if k else 1
        X = [f.numerator * (d // f.denominator) for f in x]
        bits = max((abs(v).bit_length() for v in X), default=1) + den.bit_length()
        budget.spend(m.nnz * _cost(bits))
        # q_c * den * d for every row, then the best row of each state (exactly)
        q = []
        for r in range(n_rows):
            acc = consts[r] * d
            for t in range(ip[r], ip[r + 1]):
                acc += nums[t] * X[idx[t]]
            q.append(acc if dx is None else Fraction(acc) / dx[r])
        best = [q[int(c)] for c in cur]
        choice = cur.copy()
        for r in range(n_rows):
            i = owner[r]
            if (q[r] < best[i]) if minimize else (q[r] > best[i]):
                best[i] = q[r]
                choice[i] = r
        if np.array_equal(choice, cur):
            return x, cur, iterations
        cur = choice
    raise SolverError(f"exact policy iteration did not end within {max_iterations:,} steps")


def float_bounds(x: Sequence[Fraction]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(values, lower, upper)``: per rational, the nearest float and the largest float
    at most and the smallest float at least it (equal to the value when it is a float;
    +-inf beyond the float range)."""
    k = len(x)
    v = np.empty(k)
    lo = np.empty(k)
    hi = np.empty(k)
    for i, f in enumerate(x):
        try:
            fl = float(f)   # correctly rounded
        except OverflowError:
            fl = math.inf if f > 0 else -math.inf
        v[i] = fl
        if math.isinf(fl):
            lo[i], hi[i] = (np.finfo(np.float64).max, math.inf) if fl > 0 else (
                -math.inf, -np.finfo(np.float64).max)
            continue
        e = Fraction(fl)
        lo[i] = fl if e <= f else math.nextafter(fl, -math.inf)
        hi[i] = fl if e >= f else math.nextafter(fl, math.inf)
    return v, lo, hi
