"""Discounted-reward MDP solvers: linear programming, policy iteration, value iteration.

The one engine of discounted rewards: synthesis optimises the paper's per-pair
discounted utility with it (:mod:`synth.rabin_reward`, through :mod:`synth.discounted`),
and the checker answers PRISM's and Storm's ``R{"r"}max=? [ Cdiscount=g ]`` with it
(:func:`discounted_value`: the LP cross-checked by policy iteration, bounds certified).

All three solve the same problem. Given an MDP in choice-row form, a reward
``W[s]`` per *state* and a discount factor ``0 < gamma < 1``, find the optimal
utility ``U*`` with

    U*(s) = W[s] + gamma * max_{c in choices(s)} sum_t P[c, t] U*(t)

and a stationary deterministic policy attaining it (the paper's Definition 5:
``U_pi = sum_n gamma^n P_pi^n W``). A policy is an int64 array giving, for every
state, the GLOBAL index of the chosen choice row.

They return one frozen :class:`DiscountedResult`. Its ``status`` uses this
package's vocabulary:

``"optimal"``
    Policy iteration stopped with no improving choice (values are the exact
    evaluation of the returned policy, up to floating point), or the LP solver
    reported an optimal solution and its greedy policy was polished by policy
    iteration.
``"converged"``
    Value iteration met its stopping rule: the values are eps-optimal (see
    :func:`solve_discounted`), the policy is the greedy one.
``"inaccurate"``
    The LP solver reported an inaccurate solution. Never taken as an answer:
    the policy is empty and ``values`` are the solver's (for diagnosis only).
``"infeasible"``, ``"unbounded"``, ``"solver_error"``
    The LP solver's verdicts (impossible for a valid MDP; reported, not hidden).
``"max_iterations"``
    The iteration limit was hit (policy is the last one; not an answer).

:attr:`DiscountedResult.ok` is true only for ``"optimal"`` and ``"converged"``.

Tolerances are relative to the scale of the problem,
``scale = max(1, ||W||_inf / (1 - gamma))`` (the largest possible ``|U|``):
an absolute tolerance is ``tol * scale``.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
import warnings
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

from ltlmdp import linalg
from ltlmdp.errors import InconsistencyError, ModelError, ParameterError, PolicyError, SolverError
from ltlmdp.mdp import MDP
from ltlmdp.product import concat_ranges
from ltlmdp.util import did_you_mean

__all__ = [
    "DiscountedResult",
    "METHODS",
    "STATUSES",
    "solve_discounted",
    "evaluate_policy",
    "greedy_policy",
    "bellman_residual",
    "random_mdp",
    "EVALUATIONS",
    "LPReport",
    "lp_presolve",
    "check_discount",
    "undecided_states",
    "discounted_value",
    "require_lp_agreement",
    "LP_AGREEMENT",
]

logger = logging.getLogger(__name__)

#: the solver methods, in the order the conformance suite lists them
METHODS: tuple[str, ...] = ("lp", "pi", "vi")
#: every status a result may carry
STATUSES: tuple[str, ...] = (
    "optimal", "converged", "inaccurate", "infeasible", "unbounded", "solver_error",
    "max_iterations",
)
_OK = frozenset({"optimal", "converged"})

#: default relative tolerances per method (see the module docstring)
DEFAULT_TOL: Mapping[str, float] = MappingProxyType({"lp": 1e-11, "pi": 1e-11, "vi": 1e-8})
#: relative tie tolerance of value iteration's greedy policy (kept far below its eps)
VI_TIE_TOL = 1e-13
#: default iteration limits per method (PI: evaluations; VI: sweeps; LP: polishing evaluations)
DEFAULT_MAX_ITERATIONS: Mapping[str, int] = MappingProxyType(
    {"lp": 1000, "pi": 1000, "vi": 1_000_000})

# cvxpy status -> ours
_CVXPY_STATUS = {
    "optimal": "optimal",
    "optimal_inaccurate": "inaccurate",
    "infeasible": "infeasible",
    "infeasible_inaccurate": "inaccurate",
    "unbounded": "unbounded",
    "unbounded_inaccurate": "inaccurate",
    "infeasible_or_unbounded": "infeasible",
    "user_limit": "max_iterations",
    "solver_error": "solver_error",
}


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class DiscountedResult:
    """The outcome of :func:`solve_discounted` (frozen; arrays are read-only).

    Attributes
    ----------
    values : ndarray of float64, shape (n_states,)
        The utilities ``U``. For ``"pi"`` and ``"lp"`` the exact evaluation of
        :attr:`policy`; for ``"vi"`` the last iterate.
    policy : ndarray of int64, shape (n_states,) (empty when not :attr:`ok`\\ -usable)
        Global choice row per state.
    status : str
        One of :data:`STATUSES`.
    iterations : int
        PI: policy evaluations; VI: sweeps; LP: polishing evaluations after the LP.
    residual : float
        Bellman residual ``||T U - U||_inf`` of :attr:`values`.
    seconds : float
        Wall-clock time of the whole call.
    method : str
        ``"lp"``, ``"pi"`` or ``"vi"``.
    gamma : float
    solver : str or None
        The cvxpy solver name (LP only).
    lp_values, lp_policy : ndarray or None
        LP only: the solver's raw values and their greedy policy, before polishing.
    polish_changes : int
        LP only: number of states whose choice polishing changed (0 when the
        LP's greedy policy was already optimal); a disagreement is reported here.
    lp_value_gap : float
        LP only: ``||lp_values - values||_inf`` (the LP's error against the
        exact evaluation of the final policy).
    """

    values: np.ndarray
    policy: np.ndarray
    status: str
    iterations: int
    residual: float
    seconds: float
    method: str
    gamma: float
    solver: str | None = None
    lp_values: np.ndarray | None = None
    lp_policy: np.ndarray | None = None
    polish_changes: int = 0
    lp_value_gap: float = 0.0
    extra: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def ok(self) -> bool:
        """Whether the result is an answer (status ``"optimal"`` or ``"converged"``)."""
        return self.status in _OK

    def summary(self) -> dict[str, Any]:
        """JSON-ready scalars of the result."""
        out: dict[str, Any] = {
            "method": self.method,
            "status": self.status,
            "gamma": self.gamma,
            "iterations": int(self.iterations),
            "residual": float(self.residual),
            "seconds": float(self.seconds),
        }
        if "undecided_states" in self.extra:
            out["undecided_states"] = int(self.extra["undecided_states"])
        if self.method == "lp":
            out.update(solver=self.solver, polish_changes=int(self.polish_changes),
                       lp_value_gap=float(self.lp_value_gap))
            if "lp" in self.extra:
                out["lp"] = dict(self.extra["lp"])
        return out


# --------------------------------------------------------------------------- helpers


def check_discount(gamma: float, *, closed: bool = False) -> float:
    """*gamma* as a float; :class:`~ltlmdp.errors.ParameterError` unless ``0 < gamma < 1``
    (``0 < gamma <= 1`` with *closed*). The one check of a discount factor in synth and
    checker.

    >>> check_discount(0.5)
    0.5
    >>> check_discount(1.0)
    Traceback (most recent call last):
    ...
    ltlmdp.errors.ParameterError: discount factor gamma=1.0 is not in the open interval (0, 1)
    """
    try:
        g = float(gamma)
    except (TypeError, ValueError):
        raise ParameterError(f"discount factor gamma={gamma!r} is not a number") from None
    if not (0.0 < g < 1.0 or (closed and g == 1.0)):
        where = "the interval (0, 1]" if closed else "the open interval (0, 1)"
        raise ParameterError(f"discount factor gamma={gamma!r} is not in {where}")
    return g


def _check_inputs(mdp: MDP, rewards: np.ndarray, gamma: float,
                  choice_rewards: np.ndarray | None = None) -> np.ndarray:
    w = np.asarray(rewards, dtype=np.float64)
    if w.shape != (mdp.n_states,):
        raise ModelError(f"rewards have shape {w.shape}, expected ({mdp.n_states},) (one per state)")
    if not np.all(np.isfinite(w)):
        raise ModelError("rewards must be finite")
    check_discount(gamma)
    mag = _magnitude(mdp, w, _choice_rewards(mdp, choice_rewards))
    if _scale(mag, float(gamma)) > MAX_SCALE:
        raise ParameterError(
            f"rewards up to {float(np.max(mag)):g} with gamma={gamma!r} give utilities up to "
            f"{_scale(mag, float(gamma)):g} (expected max|W| / (1 - gamma) <= {MAX_SCALE:g}, so that "
            "the solvers' arithmetic does not overflow)")
    return w


def _choice_rewards(mdp: MDP, choice_rewards: np.ndarray | None) -> np.ndarray | None:
    """The extra reward of each choice (PRISM's action rewards), checked; None for none."""
    if choice_rewards is None:
        return None
    wc = np.asarray(choice_rewards, dtype=np.float64)
    if wc.shape != (mdp.n_choices,):
        raise ModelError(f"choice rewards have shape {wc.shape}, expected ({mdp.n_choices},) "
                         "(one per choice)")
    if not np.all(np.isfinite(wc)):
        raise ModelError("choice rewards must be finite")
    return wc


def _magnitude(mdp: MDP, w: np.ndarray, wc: np.ndarray | None) -> np.ndarray:
    """Per state, the largest ``|W[s] + wc[c]|`` over its choices (``|W|`` without *wc*):
    what the scale of the problem is made of."""
    if wc is None:
        return np.abs(w)
    return np.maximum.reduceat(np.abs(w[mdp.choice_state] + wc), mdp.row_starts[:-1])


def _over_gamma(wc: np.ndarray | None, gamma: float) -> np.ndarray | None:
    """``wc / gamma``, the form in which choice rewards join the scores ``P @ U``."""
    return None if wc is None else wc / gamma


def _scores(mdp: MDP, u: np.ndarray, wcg: np.ndarray | None) -> np.ndarray:
    """The choice scores ``P @ u`` (``+ wc / gamma`` with choice rewards): a choice's value
    is ``W[s] + gamma * score``."""
    q = mdp.matrix @ u
    return q if wcg is None else q + wcg


#: the largest utility scale ``max|W| / (1 - gamma)`` the solvers accept (squares of such
#: numbers, as in residual norms, stay far from overflow)
MAX_SCALE = 1e100


def _scale(w: np.ndarray, gamma: float) -> float:
    return max(1.0, float(np.max(np.abs(w), initial=0.0)) / (1.0 - gamma))


def _check_policy(mdp: MDP, policy: np.ndarray) -> np.ndarray:
    pol = np.asarray(policy)
    if pol.shape != (mdp.n_states,) or not np.issubdtype(pol.dtype, np.integer):
        raise PolicyError(
            f"a policy must be an integer array of length {mdp.n_states} (one global choice row "
            f"per state), got shape {pol.shape} and dtype {pol.dtype}")
    pol = pol.astype(np.int64)
    lo, hi = mdp.row_starts[:-1], mdp.row_starts[1:]
    bad = np.flatnonzero((pol < lo) | (pol >= hi))
    if len(bad):
        s = int(bad[0])
        raise PolicyError(
            f"policy picks choice {int(pol[s])} for state {s}, whose choices are "
            f"{int(lo[s])}..{int(hi[s]) - 1}")
    return pol


def _policy_matrix(mdp: MDP, policy: np.ndarray) -> sp.csr_array:
    """The (n_states, n_states) matrix of the chosen rows, without fancy-index overhead."""
    lens = np.diff(mdp.indptr)[policy]
    idx = concat_ranges(mdp.indptr[policy], lens)
    indptr = np.concatenate([[0], np.cumsum(lens)])
    n = mdp.n_states
    return sp.csr_array((mdp.prob[idx], mdp.succ[idx], indptr), shape=(n, n))


#: warm-start value iteration stops when a sweep changes values by less than this x scale
WARM_START_REL = 1e-6
#: iterative evaluations must certify ||U - U_pi||_inf <= EVAL_REL_TOL * scale
EVAL_REL_TOL = 1e-12


EVALUATIONS: tuple[str, ...] = ("auto", "direct", "iterative")


def _check_evaluation(evaluation: str) -> None:
    if evaluation not in EVALUATIONS:
        raise ParameterError(f"unknown evaluation {evaluation!r}{did_you_mean(str(evaluation), EVALUATIONS)}"
                          f" (expected one of {', '.join(EVALUATIONS)})")


def _choose_evaluation(mdp: MDP, policy: np.ndarray, evaluation: str) -> str:
    """"auto": the sparse LU for small, narrow-band or grid-like systems, else BiCGSTAB
    (:func:`ltlmdp.linalg.choose_method`)."""
    if evaluation != "auto":
        return evaluation
    return linalg.choose_method(_policy_matrix(mdp, policy), evaluation)


def _evaluate(mdp: MDP, w: np.ndarray, gamma: float, policy: np.ndarray,
              mode: str = "direct", u0: np.ndarray | None = None,
              wcg: np.ndarray | None = None) -> np.ndarray:
    """``(I - gamma P_pi)^{-1} W``: sparse LU, or BiCGSTAB with a certified error bound."""
    return _evaluate_timed(mdp, w, gamma, policy, mode, u0, wcg=wcg)[0]


def _evaluate_timed(mdp: MDP, w: np.ndarray, gamma: float, policy: np.ndarray,
                    mode: str = "direct", u0: np.ndarray | None = None,
                    target: float | None = None, extended: bool = False,
                    factors: dict | None = None, wcg: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """``U_pi``, a componentwise bound on its error, and the seconds spent iterating and in
    the LU (0 when unused), by :func:`ltlmdp.linalg.solve_with_error`.

    Because ``||(I - gamma P_pi)^{-1}||_inf <= 1 / (1 - gamma)``, an iterate with
    residual ``r`` is within ``||r||_inf / (1 - gamma)`` of the exact solution;
    the iterative path (BiCGSTAB twice, then GMRES restarts, each from the last
    iterate) stops once that bound is at most *target* (default
    ``EVAL_REL_TOL * scale``) and falls back to the LU otherwise. After the LU the
    bound is per state, relative to the state's own value (``I - gamma P_pi`` has a
    nonnegative inverse): far from every reward, where values are ``1e-9`` of the
    scale and less, it is still a small fraction of them. With choice rewards (*wcg*, over
    gamma) the right-hand side is ``W + gamma * wcg[pi]``.
    """
    n = mdp.n_states
    a = sp.identity(n, format="csr", dtype=np.float64) - gamma * _policy_matrix(mdp, policy)
    rhs = w if wcg is None else w + gamma * wcg[policy]
    if target is None:
        target = EVAL_REL_TOL * _scale(np.abs(rhs), gamma)
    timings: dict[str, float] = {}
    x, err, _used = linalg.solve_with_error(
        a, rhs, method=mode, x0=None if u0 is None else np.asarray(u0, dtype=np.float64),
        atol=target * (1.0 - gamma), inner_rtol=1e-13, timings=timings, extended=extended,
        factors=factors)
    return x, err, timings.get("iterative", 0.0), timings.get("direct", 0.0)


def _improve(mdp: MDP, q: np.ndarray, eq: np.ndarray, policy: np.ndarray,
             k: int | None = None) -> np.ndarray:
    """Policy iteration's improvement with error bars: a state leaves its choice only for
    one that is better beyond doubt, ``q[c] - q[cur] > eq[c] + eq[cur]``, and then takes
    the best of those (ties: the lowest index).

    *q* are the choice scores ``P @ U`` and *eq* bounds on their errors (from the
    componentwise error of ``U``), so each decision is the one exact arithmetic would
    make, or the state keeps its choice.
    """
    cs = mdp.choice_state
    cur_q = q[policy][cs]
    cur_e = eq[policy][cs]
    better = (q - cur_q) > (eq + cur_e)
    if not better.any():
        return policy
    cand = np.where(better, q, -np.inf)
    top = _state_max(mdp, cand, k)
    is_top = better & (cand == top[cs])
    nc = mdp.n_choices
    first = np.minimum.reduceat(np.where(is_top, np.arange(nc, dtype=np.int64), nc),
                                mdp.row_starts[:-1])
    return np.where(first < nc, first, policy)


def _score_errors(mdp: MDP, u: np.ndarray, err: np.ndarray, wcg: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(P @ u, bound on its error)``: the propagated error of *u* plus the rounding of
    the products (with choice rewards *wcg*, the scores ``P @ u + wcg`` and the rounding
    of that sum)."""
    p = mdp.matrix
    q, eq = p @ u, p @ err + linalg.ROUNDING * (p @ np.abs(u))
    if wcg is None:
        return q, eq
    return q + wcg, eq + linalg.ROUNDING * np.abs(wcg)


def undecided_states(mdp: MDP, q: np.ndarray, eq: np.ndarray, policy: np.ndarray,
                     ignore: np.ndarray | None = None) -> int:
    """States (outside *ignore*) where some other choice's score is within the error bars
    of the chosen one's (``|q[c] - q[cur]| <= eq[c] + eq[cur]``) without being the same
    distribution.

    Zero means that at every such state the chosen choice is, beyond doubt, strictly
    better than every choice with another distribution: the optimal policy is unique
    there up to identical rows, and exact arithmetic ends in the same policy.
    *ignore* marks states where every policy is as good (:func:`lp_presolve`'s
    fixed states: whatever is chosen there, the run never sees another reward).
    """
    cs = mdp.choice_state
    cur = policy[cs]
    close = np.abs(q - q[cur]) <= eq + eq[cur]
    close[policy] = False
    if ignore is not None:
        close &= ~ignore[cs]
    cand = np.flatnonzero(close)
    if len(cand) == 0:
        return 0
    other = cur[cand]
    lens = np.diff(mdp.indptr)
    same = lens[cand] == lens[other]
    idx = np.flatnonzero(same)
    if len(idx):  # the same successors and probabilities: an exact tie, not undecided
        from ltlmdp.product import concat_ranges

        c1, c2 = cand[idx], other[idx]
        t1 = concat_ranges(mdp.indptr[c1], lens[c1])
        t2 = concat_ranges(mdp.indptr[c2], lens[c2])
        diff = (mdp.succ[t1] != mdp.succ[t2]) | (mdp.prob[t1] != mdp.prob[t2])
        row = np.repeat(np.arange(len(idx)), lens[c1])
        differs = np.bincount(row[diff], minlength=len(idx)) > 0
        same[idx] = ~differs
    return int(len(np.unique(cs[cand[~same]])))


def _uniform_choices(mdp: MDP) -> int:
    """The common number of choices of every state, or 0 when the counts differ."""
    counts = np.diff(mdp.row_starts)
    k = int(counts[0]) if len(counts) else 0
    return k if k > 0 and bool(np.all(counts == k)) else 0


def _state_max(mdp: MDP, q: np.ndarray, k: int | None = None) -> np.ndarray:
    """``max`` of the choice scores *q* per state.

    With the same number ``k`` of choices everywhere (gridworld products), as
    ``k - 1`` elementwise maxima of strided views: 1.5 ms against 11 ms for
    ``np.maximum.reduceat`` on the 936k choices of the 300x300 gridworld product.
    """
    if k is None:
        k = _uniform_choices(mdp)
    if 0 < k <= 8:
        out = q[0::k].copy()
        for j in range(1, k):
            np.maximum(out, q[j::k], out=out)
        return out
    return np.maximum.reduceat(q, mdp.row_starts[:-1])


def _greedy(mdp: MDP, q: np.ndarray, tol_abs: float, current: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Greedy choices w.r.t. choice scores *q*; returns (policy, best score per state).

    Deterministic tie-breaking: keep *current* unless some choice beats it by more
    than *tol_abs*; otherwise take the lowest-index choice within *tol_abs* of the best.
    """
    starts = mdp.row_starts[:-1]
    best = _state_max(mdp, q)
    near = q >= best[mdp.choice_state] - tol_abs
    nc = mdp.n_choices
    first = np.minimum.reduceat(np.where(near, np.arange(nc, dtype=np.int64), nc), starts)
    if current is None:
        return first, best
    keep = near[current]
    return np.where(keep, current, first), best


def _residual(mdp: MDP, w: np.ndarray, gamma: float, u: np.ndarray,
              wcg: np.ndarray | None = None) -> float:
    tu = w + gamma * _state_max(mdp, _scores(mdp, u, wcg))
    return float(np.max(np.abs(tu - u), initial=0.0))


# --------------------------------------------------------------------------- public helpers


def evaluate_policy(mdp: MDP, rewards: np.ndarray, gamma: float, policy: np.ndarray, *,
                    evaluation: Literal["auto", "direct", "iterative"] = "auto",
                    choice_rewards: np.ndarray | None = None) -> np.ndarray:
    """Utility ``U_pi = (I - gamma P_pi)^{-1} W`` of a stationary policy.

    *evaluation* as in :func:`solve_discounted` (sparse LU, or BiCGSTAB with a
    certified error bound of ``1e-12 * scale``); *choice_rewards* as there.

    Raises
    ------
    PolicyError
        If *policy* is not one valid global choice row per state.
    """
    w = _check_inputs(mdp, rewards, gamma, choice_rewards)
    pol = _check_policy(mdp, policy)
    _check_evaluation(evaluation)
    wcg = _over_gamma(_choice_rewards(mdp, choice_rewards), float(gamma))
    return _evaluate(mdp, w, float(gamma), pol, _choose_evaluation(mdp, pol, evaluation), wcg=wcg)


def greedy_policy(mdp: MDP, values: np.ndarray, gamma: float, *, tol: float = 1e-10,
                  current: np.ndarray | None = None,
                  choice_rewards: np.ndarray | None = None) -> np.ndarray:
    """The greedy policy ``argmax_c P[c] @ values`` per state (``wc_c + gamma P[c] @ values``
    with *choice_rewards*), with deterministic ties.

    *tol* is absolute on the scale of ``gamma * P @ values``. A state keeps its
    *current* choice unless another is better by more than *tol*; otherwise the
    lowest-index choice within *tol* of the best is taken.
    """
    u = np.asarray(values, dtype=np.float64)
    cur = None if current is None else _check_policy(mdp, current)
    wcg = _over_gamma(_choice_rewards(mdp, choice_rewards), float(gamma))
    pol, _ = _greedy(mdp, gamma * _scores(mdp, u, wcg), tol, cur)
    return pol


def bellman_residual(mdp: MDP, rewards: np.ndarray, gamma: float, values: np.ndarray, *,
                     choice_rewards: np.ndarray | None = None) -> float:
    """``||W + gamma max_a P_a U - U||_inf`` (``W + max_a (wc_a + gamma P_a U)`` with
    *choice_rewards*)."""
    w = _check_inputs(mdp, rewards, gamma, choice_rewards)
    wcg = _over_gamma(_choice_rewards(mdp, choice_rewards), float(gamma))
    return _residual(mdp, w, float(gamma), np.asarray(values, dtype=np.float64), wcg)


# --------------------------------------------------------------------------- solvers


#: improvement sweeps of PI: a state switches to the greedy choice of ``T^m U_pi``
PI_LOOKAHEAD_SWEEPS = 100


def _policy_iteration(mdp: MDP, w: np.ndarray, gamma: float, tol_abs: float, max_iter: int,
                      policy: np.ndarray, evaluation: str = "auto",
                      ignore: np.ndarray | None = None, wcg: np.ndarray | None = None,
                      ) -> tuple[np.ndarray, np.ndarray, int, str, int]:
    """Policy iteration with exact evaluations and a look-ahead improvement step.

    Returns ``(U_pi, pi, evaluations, status, undecided states)``.

    The stopping test is the classic one with error bars: no choice beats the
    current one beyond doubt, i.e. by more than the componentwise error bounds of
    both scores (:func:`_improve`; the bounds come from the evaluation, per state
    after an LU, at most ``tol_abs / 4`` after an iteration). A tolerance relative
    to the whole problem's scale instead would call choices tied a thousand steps
    from the goal, where every value is below it (the 500x500 grid at gamma =
    0.98: values of 1e-9 x scale; the policy there was arbitrary and certified
    probability 0). When some choice does improve, the next
    policy is greedy for ``V = T^m U_pi`` (``m = PI_LOOKAHEAD_SWEEPS`` Bellman
    sweeps, each one matrix-vector product) instead of ``U_pi``: since
    ``T U_pi >= U_pi`` and ``T`` is monotone, ``T V >= V >= U_pi``, so that
    policy's utility is at least ``V`` (the argument of modified policy
    iteration, Puterman 1994, Section 6.5) and the improvement is never smaller than PI's own, while
    a change travels ``m`` steps per evaluation instead of one (on the 200x200
    gridworld product 184 evaluations became about 10). If the look-ahead policy
    equals the current one, the plain greedy policy is taken.

    The look-ahead choice is an exact argmax (ties keep the current choice only
    when exactly equal): with a tolerance, ``T_pi' V`` may fall short of ``T V``
    by it and the two steps can undo each other forever (seen on the 200x200
    grid with 1e-11 x scale). Exactly greedy, ``U_pi' >= T U_pi``, which exceeds
    ``U_pi`` by more than *tol_abs* at every state the stopping test flags, so
    the iteration terminates as plain PI does.

    Iterative evaluations are accepted within ``tol_abs / 4`` of the exact
    ``U_pi`` (so comparisons of choices err by at most ``tol_abs / 2``; the
    classic bound ``U_pi >= U* - tau / (1 - gamma)`` then holds with ``1.5 tau``).
    With ``evaluation="auto"`` an iterative evaluation that falls back to the LU
    switches PI to the LU for good when the LU was the faster of the two.
    """
    p = mdp.matrix
    k_uniform = _uniform_choices(mdp)
    mode = _choose_evaluation(mdp, policy, evaluation)
    u = None
    factors: dict = {}
    for k in range(1, max_iter + 1):
        factors.clear()  # the last policy's LU, no longer needed: not two at once in memory
        u, err, t_iter, t_lu = _evaluate_timed(mdp, w, gamma, policy, mode, u,
                                               target=tol_abs / 4.0, factors=factors, wcg=wcg)
        if evaluation == "auto" and mode == "iterative" and 0.0 < t_lu < t_iter:
            logger.debug("PI: the LU (%.3g s) beat the stalled BiCGSTAB (%.3g s); LU from now on",
                         t_lu, t_iter)
            mode = "direct"
        q, eq = _score_errors(mdp, u, err, wcg)
        new = _improve(mdp, q, eq, policy, k_uniform)
        logger.debug("PI evaluation %d (%s, %.3g s + %.3g s): %d improvable states", k, mode,
                     t_iter, t_lu, int(np.count_nonzero(new != policy)))
        if np.array_equal(new, policy) and mode == "direct":
            # no choice better beyond doubt: confirm with the tighter error bars of an
            # evaluation refined in extended precision (what is left undecided is reported)
            u, err, _, _ = _evaluate_timed(mdp, w, gamma, policy, mode, u, extended=True,
                                           factors=factors, wcg=wcg)  # the same matrix: its LU
            q, eq = _score_errors(mdp, u, err, wcg)
            new = _improve(mdp, q, eq, policy, k_uniform)
        if np.array_equal(new, policy):
            return u, policy, k, "optimal", undecided_states(mdp, q, eq, policy, ignore)
        v = w + gamma * _state_max(mdp, q, k_uniform)  # the first sweep reuses P U_pi
        for _ in range(PI_LOOKAHEAD_SWEEPS - 1):
            v = w + gamma * _state_max(mdp, _scores(mdp, v, wcg), k_uniform)
        ahead, _ = _greedy(mdp, gamma * _scores(mdp, v, wcg), 0.0, policy)  # exact argmax: see above
        policy = ahead if not np.array_equal(ahead, policy) else new
    q, eq = _score_errors(mdp, u, err, wcg)
    return u, policy, max_iter, "max_iterations", undecided_states(mdp, q, eq, policy, ignore)


def _value_iteration(mdp: MDP, w: np.ndarray, gamma: float, eps: float, max_iter: int,
                     u0: np.ndarray | None, wcg: np.ndarray | None = None
                     ) -> tuple[np.ndarray, int, str]:
    p = mdp.matrix
    k_uniform = _uniform_choices(mdp)
    u = np.zeros_like(w) if u0 is None else np.asarray(u0, dtype=np.float64).copy()
    threshold = eps * (1.0 - gamma) / (2.0 * gamma)
    for k in range(1, max_iter + 1):
        nu = w + gamma * _state_max(mdp, p @ u if wcg is None else p @ u + wcg, k_uniform)
        diff = float(np.max(np.abs(nu - u), initial=0.0))
        u = nu
        if diff < threshold:
            return u, k, "converged"
    return u, max_iter, "max_iterations"


#: LP solvers chosen by ``solver="auto"`` (see :func:`_lp_structure_solver`), measured on
#: the harness's products at gamma = 0.98 (LP only, 2 cores; "free" states are those the
#: presolve leaves; "warm": :data:`LP_SOLVER_WARM`, its pivots in brackets):
#:
#: ========================== ====== ======== ========= ======= ======== ==============
#: product                    free   Clarabel HiGHS IPM simplex PDLP     warm
#: ========================== ====== ======== ========= ======= ======== ==============
#: grid 100x100               16,039 2.4 s    46 s      37 s    > 13 min 23 s (11,966)
#: random 10k                 9,496  103 s    2.4 s     62 s    1.1 s    23 s (9)
#: random 50k                 47,478 --       320 s     --      12 s     > 2 min
#: coin4 (PRISM), pair 0      13,574 6.6 s    --        --      --       0.6 s (12)
#: coin4 (PRISM), pair 1      28,246 32 s     --        --      --       0.4 s (56)
#: mutual4 (PRISM)            27,600 25 s     13 s      1.5 s   5.5 s    0.5 s (0)
#: rabin3 (PRISM)             27,766 --       11 s      46 s    42 s     0.3 s (0)
#: phil-nofair4 (PRISM)       9,440  39 s     4.0 s     6.0 s   58 s     0.1 s (0)
#: phil-nofair5 (PRISM)       93,344 > 24 GB  121 s*    > 5 min 101 s*   1.0-2.3 s (0)
#: ========================== ====== ======== ========= ======= ======== ==============
#:
#: (* whole process. The older columns were measured on earlier products of the same
#: models; simplex is HiGHS's own start: on phil-nofair5 the dual simplex from the
#: first-choice policy's basis took 62,738 pivots, 200 s.) Clarabel's sparse LDL^T of the KKT system stays sparse on
#: grid-like (planar) models only; on random long-range transitions every factorisation
#: fills in (the warm simplex's first basis LU too), and HiGHS's first-order PDLP
#: (matrix-vector products only) is the one that scales. rabin3 goes to HiGHS's IPM under
#: ``"auto"`` (its first-choice chain is one PI evaluates iteratively), although the warm
#: simplex is faster there: the rule does not tell it from a random model.
LP_SOLVER_PLANAR = "CLARABEL"
LP_SOLVER_EXPANDER = "HIGHS-PDLP"
LP_SOLVER_EXPANDER_SMALL = "HIGHS-IPM"
#: ``"auto"`` takes PDLP for expander-like models from this many free states up (below,
#: HiGHS's interior point method is as fast and more accurate; above, its factorisations
#: fill in: see ``python -m benchmarks lp``'s dense rows in docs/benchmarks.md)
LP_PDLP_MIN_STATES = 8_000
#: pseudo solver names: HiGHS through cvxpy with one of its LP algorithms
_HIGHS_ALGORITHMS = {"HIGHS-PDLP": "pdlp", "HIGHS-IPM": "ipm", "HIGHS-SIMPLEX": "simplex"}
#: optimality tolerance given to PDLP (relative; its default 1e-7 leaves the greedy policy
#: of its values a few policy-iteration steps from the optimum on the random models)
PDLP_TOLERANCE = 1e-9


@dataclass(frozen=True)
class LPReport:
    """What the LP solve did and how good its answer is, by the LP's own measures.

    Attributes
    ----------
    solver : str
        The solver used (``"auto"`` resolved).
    status : str
        Its verdict, in :data:`STATUSES` vocabulary.
    fixed_states : int
        States whose value the presolve fixed (closed sets of one reward value
        ``r``, whose value is ``r / (1 - gamma)`` under every policy); they are
        not LP variables.
    variables, constraints : int
        Size of the LP that was solved (free states; their choices).
    objective, dual_objective : float
        ``sum(U)`` over the free states and the dual's ``b^T y`` (the LP is solved
        with rewards scaled to ``max |W| = 1``; both are reported in that scale).
    duality_gap : float
        ``|objective - dual_objective| / max(1, |objective|)``.
    primal_residual : float
        Largest violation of a constraint ``U(s) >= W(s) + gamma P_c U``, in
        units of ``scale = max(1, max|W| / (1 - gamma))`` (relative).
    dual_residual : float
        ``max(||A^T y - 1||_inf, max(-y))``: how far the duals are from feasible.
    seconds : float
        Time of presolve, model building and the solver call.
    simplex_iterations : int or None
        :data:`LP_SOLVER_WARM` only: the dual simplex's pivots from its starting basis.
    start_sweeps : int or None
        :data:`LP_SOLVER_WARM` only: the value-iteration sweeps of the greedy policy whose
        basis the simplex started from.
    fallback_from : str or None
        ``"HIGHS-WARM"`` when ``"auto"`` took it first and HiGHS found its start dual
        infeasible (which it is not in exact arithmetic), so that *solver* ran instead.
    solver_seconds : float or None
        The solver's own time within *seconds* (HiGHS's runs; cvxpy's solver call without
        its compilation of the problem).
    compile_seconds : float or None
        cvxpy solvers only: cvxpy's compilation (canonicalisation) of the problem.
    """

    solver: str
    status: str
    fixed_states: int
    variables: int
    constraints: int
    objective: float
    dual_objective: float
    duality_gap: float
    primal_residual: float
    dual_residual: float
    seconds: float
    simplex_iterations: int | None = None
    start_sweeps: int | None = None
    fallback_from: str | None = None
    solver_seconds: float | None = None
    compile_seconds: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {k: (float(v) if isinstance(v, float) else v) for k, v in self.__dict__.items()
                if v is not None}


#: :func:`lp_presolve` searches for at most this many distinct rewards (the most frequent)
PRESOLVE_MAX_VALUES = 16


def lp_presolve(mdp: MDP, w: np.ndarray, gamma: float,
                choice_rewards: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States whose optimal value is fixed by graph, and those values.

    A state from which no path reaches a state of another reward stays among
    states of its own reward ``r`` forever, under every policy: its value is
    ``r / (1 - gamma)`` (absorbing sets, sinks, the rejecting part of a product).
    One backward search per distinct reward, for the :data:`PRESOLVE_MAX_VALUES` most
    frequent ones. With *choice_rewards* the reward of a choice is ``W[s] + wc[c]``, and
    the states are those that reach no choice of another reward.
    """
    from checker.graph import can_reach

    fixed = np.zeros(mdp.n_states, dtype=bool)
    values = np.zeros(mdp.n_states)
    wc = _choice_rewards(mdp, choice_rewards)
    tot = w if wc is None else w[mdp.choice_state] + wc
    uniq, counts = np.unique(tot, return_counts=True)
    for r in uniq[np.argsort(-counts, kind="stable")][:PRESOLVE_MAX_VALUES].tolist():
        same = tot == r
        if wc is not None:   # the states all of whose choices have reward r
            same = ~(np.bincount(mdp.choice_state[~same], minlength=mdp.n_states) > 0)
        closed = same & ~can_reach(mdp, ~same) if not same.all() else same
        fixed |= closed
        values[closed] = r / (1.0 - gamma)
    return fixed, values


def _lp_structure_solver(mdp: MDP, w: np.ndarray, gamma: float, free: np.ndarray,
                         wcg: np.ndarray | None = None
                         ) -> tuple[str, tuple[np.ndarray, int] | None]:
    """The LP solver ``"auto"`` takes, by the structure of the free states' graph and by
    how good a start value-iteration sweeps give the warm simplex; returns the solver's
    name and, for :data:`LP_SOLVER_WARM`, its start (:func:`_lp_start`).

    On random long-range transitions, where policy iteration evaluates iteratively
    (:func:`ltlmdp.linalg.choose_method` on the first-choice chain), every factorisation
    fills in, the simplex's basis LU included: HiGHS's first-order PDLP from
    :data:`LP_PDLP_MIN_STATES` free states up, its interior point method below.
    Otherwise :data:`LP_SOLVER_WARM`, unless the sweeps have not reached more than
    :data:`LP_WARM_MAX_UNREACHED` of the free states (their values are still 0: no
    reward within :data:`LP_START_SWEEPS` steps, as far from the goal on large grids,
    where the simplex then needs thousands of pivots): then Clarabel when the graph of
    all choices is planar-like (bandwidth after reverse Cuthill-McKee at most
    :data:`ltlmdp.linalg.PLANAR_BANDWIDTH_FACTOR` x sqrt(n); its sparse LDL^T stays
    sparse there), HiGHS's interior point method if not. The measurements are at
    :data:`LP_SOLVER_PLANAR`.
    """
    idx = np.flatnonzero(free)
    n = len(idx)
    first = _policy_matrix(mdp, mdp.row_starts[:-1].astype(np.int64))[idx][:, idx]
    if linalg.choose_method(first) == "iterative":
        return (LP_SOLVER_EXPANDER if n >= LP_PDLP_MIN_STATES else LP_SOLVER_EXPANDER_SMALL), None
    start, sweeps, u0 = _lp_start(mdp, w, gamma, wcg)
    if np.count_nonzero(u0[idx] == 0.0) <= LP_WARM_MAX_UNREACHED * n:
        return LP_SOLVER_WARM, (start, sweeps)
    return _lp_factorising_solver(mdp, free), None


def _lp_factorising_solver(mdp: MDP, free: np.ndarray) -> str:
    """Clarabel on planar-like models, HiGHS's interior point method otherwise (see
    :func:`_lp_structure_solver`)."""
    idx = np.flatnonzero(free)
    n = len(idx)
    rows = np.flatnonzero(free[mdp.choice_state])
    to_free = np.full(mdp.n_states, -1, dtype=np.int64)
    to_free[idx] = np.arange(n)
    g = mdp.matrix[rows][:, idx].tocoo()
    graph = sp.csr_array((np.ones(g.nnz), (to_free[mdp.choice_state[rows]][g.row], g.col)),
                         shape=(n, n))
    if linalg.rcm_bandwidth(graph) <= linalg.PLANAR_BANDWIDTH_FACTOR * np.sqrt(n):
        return LP_SOLVER_PLANAR
    return LP_SOLVER_EXPANDER_SMALL


def _lp_start(mdp: MDP, w: np.ndarray, gamma: float, wcg: np.ndarray | None = None
              ) -> tuple[np.ndarray, int, np.ndarray]:
    """The warm simplex's starting policy: greedy (exact argmax, ties to the lowest index)
    for at most :data:`LP_START_SWEEPS` value-iteration sweeps from 0, stopped as PI's
    warm start is (:data:`WARM_START_REL`); returns ``(policy, sweeps, values)``."""
    mag = _magnitude(mdp, w, None if wcg is None else wcg * gamma)
    eps = WARM_START_REL * _scale(mag, gamma) * 2.0 * gamma / (1.0 - gamma)
    u0, sweeps, _ = _value_iteration(mdp, w, gamma, eps, LP_START_SWEEPS, None, wcg)
    start, _ = _greedy(mdp, gamma * _scores(mdp, u0, wcg), 0.0, None)
    return start, int(sweeps), u0


#: the solver that starts HiGHS's dual simplex from the basis of a greedy policy
#: (:func:`_lp_highs_warm`)
LP_SOLVER_WARM = "HIGHS-WARM"
#: at most this many value-iteration sweeps (from 0, stopped as PI's warm start is, see
#: :data:`WARM_START_REL`) choose the policy whose basis the warm dual simplex starts from
LP_START_SWEEPS = 100
#: ``"auto"`` takes the warm simplex only when the sweeps leave at most this fraction of
#: the free states at value 0 (unreached; 60% on the 100x100 grid's product, at most 0.4%
#: on the PRISM models' products)
LP_WARM_MAX_UNREACHED = 0.05

_HIGHS_STATUS = {"Optimal": "optimal", "Infeasible": "infeasible", "Unbounded": "unbounded",
                 "Primal infeasible or unbounded": "infeasible",
                 "Time limit reached": "max_iterations", "Iteration limit reached": "max_iterations"}


def _lp_highs_warm(mdp: MDP, w: np.ndarray, gamma: float, a: sp.csr_array, rhs: np.ndarray,
                   rows: np.ndarray, f_idx: np.ndarray, options: Mapping[str, Any],
                   first: tuple[np.ndarray, int] | None = None,
                   wcg: np.ndarray | None = None
                   ) -> tuple[np.ndarray | None, np.ndarray | None, str, dict[str, int]]:
    """The LP ``min sum(x) s.t. a x >= rhs`` by HiGHS's dual simplex (through highspy,
    which cvxpy installs with HiGHS), started from the basis of a policy.

    Every deterministic policy ``pi`` gives a basis of this LP: the free states' values
    and the slacks of the choices ``pi`` does not take are basic, the rows of the choices
    it takes are tight. That basis is dual feasible whatever ``pi`` is (its duals
    ``(I - gamma P_pi)^{-T} 1`` are nonnegative) and primal feasible exactly when ``pi``
    is optimal, so the dual simplex starts there and pivots until the LP's own
    optimality conditions hold. The policy is the greedy one of at most
    :data:`LP_START_SWEEPS` value-iteration sweeps from 0 (matrix-vector products): on the
    93,344-state product of phil-nofair5 the simplex needs 62,738 pivots (200 s) from the
    first-choice policy's basis and none from that one (its basis is already optimal;
    10 sweeps suffice there), on coin4_K2's products 0 to 12. The optimality is the
    LP's own: the basis is primal feasible for every constraint and its duals feasible
    (both reported by :func:`_lp`), whoever proposed it.

    *options* are HiGHS options (name: value, e.g. ``simplex_iteration_limit``), set
    after this function's own; *first* is ``(policy, sweeps)`` of :func:`_lp_start`
    when the caller has it already. Returns ``(x, duals, status, {"simplex_iterations",
    "start_sweeps"})``; ``x`` and ``duals`` are None when HiGHS gives no optimal basis.
    """
    try:
        import highspy
    except ImportError as exc:  # pragma: no cover - cvxpy depends on highspy
        raise ParameterError(f"the LP solver {LP_SOLVER_WARM} needs highspy ({exc})") from exc
    start, sweeps = _lp_start(mdp, w, gamma, wcg)[:2] if first is None else first
    row_of = np.full(mdp.n_choices, -1, dtype=np.int64)
    row_of[rows] = np.arange(len(rows))
    tight = row_of[start[f_idx]]
    nr, nv = a.shape
    ac = a.tocsc()
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = nv, nr
    lp.col_cost_ = np.ones(nv)
    lp.col_lower_ = np.full(nv, -highspy.kHighsInf)
    lp.col_upper_ = np.full(nv, highspy.kHighsInf)
    lp.row_lower_ = np.asarray(rhs, dtype=np.float64)
    lp.row_upper_ = np.full(nr, highspy.kHighsInf)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = ac.indptr
    lp.a_matrix_.index_ = ac.indices
    lp.a_matrix_.value_ = ac.data
    del ac
    basis = highspy.HighsBasis()
    basis.col_status = [highspy.HighsBasisStatus.kBasic] * nv
    row_status = np.full(nr, highspy.HighsBasisStatus.kBasic, dtype=object)
    row_status[tight] = highspy.HighsBasisStatus.kLower
    basis.row_status = row_status.tolist()
    basis.valid = True
    with _no_c_stdout():  # HiGHS's banner goes to the process's stdout
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("solver", "simplex")
        h.setOptionValue("simplex_strategy", 1)  # dual simplex
        h.setOptionValue("presolve", "off")      # the basis is of the LP as given
        for key in options:
            if h.getOptionValue(str(key))[0] != highspy.HighsStatus.kOk:
                raise ParameterError(f"HiGHS has no option {key!r}")
        h.passModel(lp)
        t_run = time.perf_counter()
        if h.setBasis(basis) != highspy.HighsStatus.kOk:
            raise SolverError(f"HiGHS rejected the starting basis of {LP_SOLVER_WARM}")
        # no pivot first: the basis is dual feasible in exact arithmetic, and HiGHS must
        # find it so (on largergrid-reach's product its factorisation of that basis gave
        # duals of 1e218 and the process later died in the simplex)
        limit = h.getOptionValue("simplex_iteration_limit")[1]
        h.setOptionValue("simplex_iteration_limit", 0)
        h.run()
        if h.getInfo().num_dual_infeasibilities != 0:
            return None, None, "solver_error", {"simplex_iterations": 0,
                                                "start_sweeps": int(sweeps),
                                                "solver_seconds": time.perf_counter() - t_run}
        h.setOptionValue("simplex_iteration_limit", limit)
        for key, value in options.items():
            if h.setOptionValue(str(key), value) != highspy.HighsStatus.kOk:
                raise ParameterError(f"HiGHS option {key}={value!r} was not accepted")
        h.run()
    more = {"simplex_iterations": int(h.getInfo().simplex_iteration_count),
            "start_sweeps": int(sweeps), "solver_seconds": time.perf_counter() - t_run}
    status = _HIGHS_STATUS.get(h.modelStatusToString(h.getModelStatus()), "solver_error")
    if status != "optimal":
        return None, None, status, more
    sol = h.getSolution()
    return (np.asarray(sol.col_value, dtype=np.float64), np.asarray(sol.row_dual, dtype=np.float64),
            status, more)


@contextmanager
def _no_c_stdout() -> Iterator[None]:
    """File descriptor 1 points to /dev/null for the duration (restored after).

    HiGHS prints a banner on the process's stdout whenever one of its objects is
    created, whatever its options (cvxpy creates several), which would corrupt a
    JSON document the caller writes there; the library itself never prints.
    """
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real stdout (captured, closed)
        fd = 1
    try:
        sys.stdout.flush()
        saved = os.dup(fd)
    except OSError:
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(null)


def _lp(mdp: MDP, w: np.ndarray, gamma: float, solver: str,
        solver_options: Mapping[str, Any] | None, wc: np.ndarray | None = None
        ) -> tuple[np.ndarray | None, str, LPReport | None]:
    """Solve the primal LP; returns ``(values or None, status, report)``.

    ``min sum(U_F)`` subject to ``U(s) - gamma P_c[F] U_F >= W(s) (+ wc_c) + gamma P_c[X] U_X``
    for every choice ``c`` of a free state ``s``, where ``X`` are the states the
    presolve fixed (:func:`lp_presolve`) and ``F`` the others; rewards are scaled to
    ``max |W (+ wc)| = 1``. Solved with *solver* (``"auto"``: by structure, see
    :func:`_lp_structure_solver`; ``"HIGHS-WARM"``: :func:`_lp_highs_warm`;
    ``"HIGHS-PDLP"`` / ``"HIGHS-IPM"`` /
    ``"HIGHS-SIMPLEX"``: HiGHS with that algorithm; any other installed cvxpy solver
    by name).
    """
    t0 = time.perf_counter()
    name = solver.upper()
    if name not in ("AUTO", LP_SOLVER_WARM):  # cvxpy's import (0.5 s) only when it is used
        import cvxpy as cp

        installed = cp.installed_solvers()
        highs = {*_HIGHS_ALGORITHMS, LP_SOLVER_WARM} if "HIGHS" in installed else set()
        known = set(installed) | {"AUTO"} | highs
        if name not in known:
            raise ParameterError(
                f"cvxpy solver {solver!r} is not installed{did_you_mean(name, known)} "
                f"(installed: auto, {', '.join(installed)}"
                f"{', ' + ', '.join(sorted(highs)) if highs else ''})")
    n = mdp.n_states
    wcg = _over_gamma(wc, gamma)
    fixed, fixed_values = lp_presolve(mdp, w, gamma, wc)
    free = ~fixed
    first = None
    more: dict[str, Any] = {}
    if name == "AUTO":
        name, first = (_lp_structure_solver(mdp, w, gamma, free, wcg) if free.any()
                       else (LP_SOLVER_WARM, None))
    vals = fixed_values.copy()
    if not free.any():
        report = LPReport(name, "optimal", int(fixed.sum()), 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0,
                          time.perf_counter() - t0)
        return vals, "optimal", report
    # values in [-1, 1] / (1 - gamma)
    c = max(float(np.max(_magnitude(mdp, w, wc), initial=0.0)), 1e-300)
    f_idx = np.flatnonzero(free)
    pos = np.full(n, -1, dtype=np.int64)
    pos[f_idx] = np.arange(len(f_idx))
    cs = mdp.choice_state
    rows = np.flatnonzero(free[cs])                     # choices of free states
    p = mdp.matrix[rows]
    p_free = p[:, f_idx]
    rhs = (w[cs[rows]] + gamma * (p @ (fixed_values * fixed))) / c
    if wc is not None:
        rhs += wc[rows] / c
    del p
    s_ind = sp.csr_array((np.ones(len(rows)), (np.arange(len(rows)), pos[cs[rows]])),
                         shape=(len(rows), len(f_idx)))
    a = (s_ind - gamma * p_free).tocsr()
    del s_ind, p_free
    if name == LP_SOLVER_WARM:
        x, y, status, iters = _lp_highs_warm(mdp, w, gamma, a, rhs, rows, f_idx,
                                             solver_options or {}, first, wcg)
        if x is None and first is not None and iters["simplex_iterations"] == 0:
            # "auto", and HiGHS did not take the start as dual feasible: factorise instead
            more = {"fallback_from": LP_SOLVER_WARM}
            name = _lp_factorising_solver(mdp, free)
            logger.info("LP: HiGHS found the warm start dual infeasible; %s instead", name)
        elif x is None:
            return None, status, LPReport(name, status, int(fixed.sum()), len(f_idx), len(rows),
                                          math.nan, math.nan, math.nan, math.nan, math.nan,
                                          time.perf_counter() - t0, **iters)
        else:
            return _lp_finish(name, status, fixed, f_idx, rows, a, rhs, x, y, gamma, c, vals,
                              t0, iters)
    import cvxpy as cp

    u = cp.Variable(len(f_idx))
    cons = [a @ u >= rhs]
    prob = cp.Problem(cp.Minimize(cp.sum(u)), cons)
    opts = dict(solver_options or {})
    cvx_name = name
    if name in _HIGHS_ALGORITHMS:
        cvx_name = "HIGHS"
        highs: dict[str, Any] = {"solver": _HIGHS_ALGORITHMS[name], "output_flag": False}
        if name == "HIGHS-PDLP":
            highs["pdlp_optimality_tolerance"] = PDLP_TOLERANCE
        highs.update(opts.pop("highs_options", {}))
        opts["highs_options"] = highs
    try:
        with warnings.catch_warnings(), _no_c_stdout():
            # cvxpy warns about inaccurate solutions; the status says so and is handled below
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=cvx_name, **opts)
    except cp.error.SolverError as exc:
        raise SolverError(f"the LP solver {name} failed: {exc}") from exc
    more = {**more, **_cvxpy_times(prob)}
    status = _CVXPY_STATUS.get(str(prob.status), "solver_error")
    if u.value is None:
        return None, status, LPReport(name, status, int(fixed.sum()), len(f_idx), len(rows),
                                      math.nan, math.nan, math.nan, math.nan, math.nan,
                                      time.perf_counter() - t0, **more)
    x = np.asarray(u.value, dtype=np.float64)
    y = cons[0].dual_value
    y = np.zeros(len(rows)) if y is None else np.asarray(y, dtype=np.float64).ravel()
    return _lp_finish(name, status, fixed, f_idx, rows, a, rhs, x, y, gamma, c, vals, t0, more)


def _cvxpy_times(prob: Any) -> dict[str, float]:
    """cvxpy's own account of a solve: the solver's time and its compilation's."""
    out = {}
    solve = getattr(getattr(prob, "solver_stats", None), "solve_time", None)
    if solve is not None:
        out["solver_seconds"] = float(solve)
    compile_time = getattr(prob, "compilation_time", None)
    if compile_time is not None:
        out["compile_seconds"] = float(compile_time)
    return out


def _lp_finish(name: str, status: str, fixed: np.ndarray, f_idx: np.ndarray, rows: np.ndarray,
               a: sp.csr_array, rhs: np.ndarray, x: np.ndarray, y: np.ndarray, gamma: float,
               c: float, vals: np.ndarray, t0: float, more: Mapping[str, Any]
               ) -> tuple[np.ndarray, str, LPReport]:
    """The LP's own optimality evidence for the normalised solution *x* with duals *y*
    (:class:`LPReport`), and the values of every state (*vals*: the fixed ones already in)."""
    objective = float(x.sum())
    dual_objective = float(rhs @ y)
    scale_n = 1.0 / (1.0 - gamma)  # the scale of the normalised values
    primal_res = float(np.max(rhs - a @ x, initial=0.0)) / max(1.0, scale_n)
    dual_res = max(float(np.max(np.abs(a.T @ y - 1.0), initial=0.0)),
                   float(np.max(-y, initial=0.0)))
    report = LPReport(name, status, int(fixed.sum()), len(f_idx), len(rows), objective,
                      dual_objective, abs(objective - dual_objective) / max(1.0, abs(objective)),
                      max(primal_res, 0.0), dual_res, time.perf_counter() - t0, **more)
    vals[f_idx] = x * c
    return vals, status, report


def solve_discounted(
    mdp: MDP,
    rewards: np.ndarray,
    gamma: float,
    *,
    method: Literal["lp", "pi", "vi"] = "pi",
    solver: str = "auto",
    tol: float | None = None,
    max_iterations: int | None = None,
    initial_policy: np.ndarray | None = None,
    solver_options: Mapping[str, Any] | None = None,
    evaluation: Literal["auto", "direct", "iterative"] = "auto",
    warm_start_sweeps: int = 0,
    choice_rewards: np.ndarray | None = None,
) -> DiscountedResult:
    """Maximise the expected discounted utility ``sum_n gamma^n P_pi^n W``.

    Parameters
    ----------
    mdp : MDP
        Any model (a product's ``.mdp`` included).
    rewards : ndarray, shape (n_states,)
        Reward ``W[s]`` collected in state ``s`` (the paper's state rewards).
    choice_rewards : ndarray, shape (n_choices,), optional
        A reward ``wc[c]`` collected, besides ``W[s]``, when choice ``c`` is taken (PRISM's
        action rewards): ``U(s) = W[s] + max_c (wc[c] + gamma P_c U)``. Without it every
        computation is that of state rewards alone.
    gamma : float
        Discount factor in (0, 1).
    method : {"lp", "pi", "vi"}
        ``"pi"`` (default): policy iteration. Evaluation by a sparse LU solve of
        ``(I - gamma P_pi) U = W`` (or BiCGSTAB, see *evaluation*) with a
        componentwise bound on its error (:func:`ltlmdp.linalg.solve_with_error`);
        improvement vectorised over choice rows, a state leaving its choice only
        for one better beyond the error bars of both (so each decision is the one
        exact arithmetic makes; the bars are relative to each state's own value,
        down to states a thousand steps from any reward), then the best such one.
        When some state improves, the next policy is greedy for ``T^m U_pi``
        (``m = PI_LOOKAHEAD_SWEEPS`` Bellman sweeps; see ``_policy_iteration``),
        which improves at least as much as PI's step. When nothing improves, the
        last evaluation is refined in extended precision and the test repeated;
        then PI stops. ``extra["undecided_states"]`` counts the states (outside
        those whose value no policy changes, :func:`lp_presolve`) where another
        choice with a different distribution stays within the error bars of the
        chosen one: 0 means the optimal policy is unique there and exact
        arithmetic ends in the same one. Values are exact for the policy up to
        the error bars (at most ``tol * scale / 4`` after an iterative
        evaluation), so ``U_pi >= U* - tau / (1 - gamma)`` with ``tau = tol * scale``.

        ``"lp"``: the primal LP ``min sum(U) s.t. U[s] >= W[s] + gamma P_c U`` for
        every choice row ``c`` of ``s``, as one sparse constraint
        ``(S - gamma P) U >= W[choice_state]`` (``S`` the choice-to-state
        indicator), after a presolve that fixes the values of states that can
        never reach a state of another reward (:func:`lp_presolve`), solved with
        *solver* (``"auto"``: Clarabel through cvxpy on planar-like models, else
        ``"HIGHS-WARM"``, HiGHS's dual simplex started from the basis of the
        greedy policy of value-iteration sweeps, :func:`_lp_highs_warm`; see
        :func:`_lp_structure_solver`; or any installed cvxpy solver by name, or
        ``"HIGHS-PDLP"`` / ``"HIGHS-IPM"`` / ``"HIGHS-SIMPLEX"``: HiGHS through
        cvxpy with that algorithm). The LP's own optimality evidence
        (duality gap, primal and dual residuals, :class:`LPReport`) is in
        ``extra["lp"]``. The LP's greedy policy is then polished by policy
        iteration started from it, so ``"lp"`` and ``"pi"`` return policies of
        equal value; how much the polish changed is reported in
        ``polish_changes`` and ``lp_value_gap``. An inaccurate or failed LP is
        never used: the result then has that status and an empty policy.

        ``"vi"``: value iteration from ``U = 0``, stopped at the first sweep with
        ``||U_{k+1} - U_k||_inf < eps (1 - gamma) / (2 gamma)``, where
        ``eps = tol * scale``. Then ``||U_{k+1} - U*||_inf < eps / 2`` and the
        greedy policy of ``U_{k+1}`` is eps-optimal (Puterman 1994, Thm 6.3.1;
        its ties are broken within ``1e-13 * scale``, far below eps).
        It needs about ``log(1 / (tol (1 - gamma))) / (1 - gamma)`` sweeps.
    solver : str
        LP solver for ``"lp"`` (ignored otherwise): ``"auto"`` (default) or a name, see above.
    tol : float, optional
        Relative tolerance; the absolute one is ``tol * scale`` with
        ``scale = max(1, ||W||_inf / (1 - gamma))``. Default
        :data:`DEFAULT_TOL` per method.
    max_iterations : int, optional
        Default :data:`DEFAULT_MAX_ITERATIONS` per method.
    initial_policy : ndarray, optional
        Start policy of ``"pi"`` (default: the first choice of every state, or
        the warm start below).
    warm_start_sweeps : int
        ``"pi"`` without *initial_policy*: start from the greedy policy of at
        most this many value-iteration sweeps from 0, stopping once a sweep
        changes no value by more than ``WARM_START_REL * scale`` (cheap
        matrix-vector products that save policy evaluations on models where
        values travel far, e.g. grids).
    solver_options : mapping, optional
        Extra keyword arguments for cvxpy's ``Problem.solve`` (HiGHS option values
        with ``"HIGHS-WARM"``).
    evaluation : {"auto", "direct", "iterative"}
        How PI (and the LP's polish) evaluates a policy. ``"direct"``: sparse LU
        (``scipy.sparse.linalg.splu``). ``"iterative"``: BiCGSTAB, warm-started
        from the previous values, accepted only when its residual certifies
        ``||U - U_pi||_inf <= 1e-12 * scale`` (else the LU is used). ``"auto"``
        (default): LU up to 5000 states or when ``n * bandwidth`` after reverse
        Cuthill-McKee is at most 2e7 (grid-like models), BiCGSTAB otherwise
        (models with long-range transitions, where LU fill-in explodes).

    Returns
    -------
    DiscountedResult

    Raises
    ------
    ModelError
        If *rewards* do not have one finite entry per state.
    ParameterError
        For *gamma* outside (0, 1), an unknown method, evaluation or solver, or a
        non-positive *tol*.
    SolverError
        For an LP solver that raised.

    Examples
    --------
    >>> from ltlmdp.mdp import MDPBuilder
    >>> b = MDPBuilder(); s0, s1 = b.add_state(), b.add_state(labels=["g"])
    >>> b.add_choice(s0, "stay", {s0: 1.0}); b.add_choice(s0, "go", {s1: 1.0})
    >>> b.add_choice(s1, "stay", {s1: 1.0})
    >>> m = b.build()
    >>> r = solve_discounted(m, np.array([0.0, 1.0]), 0.5)
    >>> r.status, r.policy.tolist(), r.values.round(6).tolist()
    ('optimal', [1, 2], [1.0, 2.0])
    """
    t0 = time.perf_counter()
    _check_evaluation(evaluation)
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r}{did_you_mean(str(method), METHODS)} "
                          f"(expected one of {', '.join(METHODS)})")
    w = _check_inputs(mdp, rewards, gamma, choice_rewards)
    gamma = float(gamma)
    wc = _choice_rewards(mdp, choice_rewards)
    wcg = _over_gamma(wc, gamma)
    rel = DEFAULT_TOL[method] if tol is None else float(tol)
    if not rel > 0:
        raise ParameterError(f"tol must be positive, got {tol!r}")
    max_iter = DEFAULT_MAX_ITERATIONS[method] if max_iterations is None else int(max_iterations)
    scale = _scale(_magnitude(mdp, w, wc), gamma)
    tol_abs = rel * scale
    n = mdp.n_states

    if method == "pi":
        if initial_policy is not None:
            pol0 = _check_policy(mdp, initial_policy)
        elif warm_start_sweeps > 0:
            # sweep until a sweep changes no value by more than WARM_START_REL * scale:
            # values must have travelled across the model, or PI needs about as many
            # evaluations as the model is wide (113 on a 100x100 grid after 200 sweeps)
            eps = WARM_START_REL * scale * 2.0 * gamma / (1.0 - gamma)
            u0, _, _ = _value_iteration(mdp, w, gamma, eps, int(warm_start_sweeps), None, wcg)
            pol0, _ = _greedy(mdp, gamma * _scores(mdp, u0, wcg), tol_abs, None)
        else:
            pol0 = mdp.row_starts[:-1].astype(np.int64)
        u, pol, k, status, undecided = _policy_iteration(
            mdp, w, gamma, tol_abs, max_iter, pol0, evaluation, lp_presolve(mdp, w, gamma, wc)[0],
            wcg)
        res = _residual(mdp, w, gamma, u, wcg)
        logger.debug("PI: %d evaluations, residual %.3g, %d undecided states", k, res, undecided)
        return DiscountedResult(_ro(u), _ro(pol), status, k, res, time.perf_counter() - t0,
                                "pi", gamma, extra=MappingProxyType({"undecided_states": undecided}))

    if method == "vi":
        u, k, status = _value_iteration(mdp, w, gamma, tol_abs, max_iter, None, wcg)
        pol, _ = _greedy(mdp, gamma * _scores(mdp, u, wcg), VI_TIE_TOL * scale, None)
        res = _residual(mdp, w, gamma, u, wcg)
        logger.debug("VI: %d sweeps, residual %.3g", k, res)
        return DiscountedResult(_ro(u), _ro(pol), status, k, res, time.perf_counter() - t0,
                                "vi", gamma)

    # LP
    vals, status, report = _lp(mdp, w, gamma, solver, solver_options, wc)
    name = report.solver if report is not None else solver.upper()
    extra = MappingProxyType({"lp": report.to_dict()}) if report is not None else MappingProxyType({})
    if status != "optimal" or vals is None:
        logger.warning("LP solver %s returned status %s; not used", name, status)
        u = np.full(n, np.nan) if vals is None else vals
        res = float("nan") if vals is None else _residual(mdp, w, gamma, vals, wcg)
        return DiscountedResult(_ro(u), _ro(np.zeros(0, dtype=np.int64)),
                                status if status != "optimal" else "solver_error", 0, res,
                                time.perf_counter() - t0, "lp", gamma, solver=name,
                                lp_values=_ro(u), extra=extra)
    lp_pol, _ = _greedy(mdp, gamma * _scores(mdp, vals, wcg), tol_abs, None)
    u, pol, k, pstatus, undecided = _policy_iteration(
        mdp, w, gamma, tol_abs, max_iter, lp_pol, evaluation, lp_presolve(mdp, w, gamma, wc)[0],
        wcg)
    extra = MappingProxyType({**extra, "undecided_states": undecided})
    changes = int(np.count_nonzero(pol != lp_pol))
    gap = float(np.max(np.abs(vals - u), initial=0.0))
    if changes:
        logger.info("LP (%s): polishing changed %d choices; value gap %.3g", name, changes, gap)
    res = _residual(mdp, w, gamma, u, wcg)
    return DiscountedResult(_ro(u), _ro(pol), pstatus, k, res, time.perf_counter() - t0, "lp",
                            gamma, solver=name, lp_values=_ro(vals), lp_policy=_ro(lp_pol),
                            polish_changes=changes, lp_value_gap=gap, extra=extra)


# --------------------------------------------------------------------------- test models


def random_mdp(n_states: int, n_actions: int = 4, n_successors: int = 3, *,
               locality: int | None = None, absorbing: int = 0, label_density: float = 0.1,
               rng: int | np.random.Generator | None = None) -> MDP:
    """A random MDP for tests and benchmarks: every state has *n_actions* choices,
    each with up to *n_successors* distinct successors and random probabilities.

    With *locality* ``k``, successors of state ``s`` are drawn from
    ``s - k .. s + k`` (mod n), which keeps sparse LU fill-in moderate, as in
    grid-like models; without it they are uniform over all states.

    The last *absorbing* states only loop on themselves (all their choices), so
    that satisfaction probabilities are fractional. One label ``"g"`` marks each
    state with probability *label_density*.
    """
    gen = np.random.default_rng(rng)
    n, a, k = int(n_states), int(n_actions), int(n_successors)
    if n < 1 or a < 1 or k < 1:
        raise ModelError("random_mdp needs n_states, n_actions, n_successors >= 1")
    nc = n * a
    src = np.repeat(np.arange(n, dtype=np.int64), a)
    if locality is None:
        succ = gen.integers(0, n, size=(nc, k))
    else:
        succ = (src[:, None] + gen.integers(-locality, locality + 1, size=(nc, k))) % n
    if absorbing:
        trap = src >= n - int(absorbing)
        succ[trap] = src[trap, None]
    succ.sort(axis=1)
    dup = np.zeros_like(succ, dtype=bool)
    dup[:, 1:] = succ[:, 1:] == succ[:, :-1]
    p = gen.random((nc, k)) + 0.05
    p[dup] = 0.0
    p /= p.sum(axis=1, keepdims=True)
    keep = ~dup
    lens = keep.sum(axis=1)
    indptr = np.concatenate([[0], np.cumsum(lens)])
    labels = {"g": gen.random(n) < float(label_density)}
    return MDP.from_arrays(
        np.arange(0, nc + 1, a), indptr, succ[keep], p[keep],
        actions=np.tile(np.arange(a), n), action_names=[f"a{i}" for i in range(a)],
        labels=labels,
    )


# --------------------------------------------------------------------- checker


#: the LP's values and the exact evaluation of the policy-iteration-polished optimum
#: must agree within this fraction of the scale ``max|W| / (1 - gamma)`` (LP solvers
#: reach ~1e-5 and better); more is a contradiction (exit code 3)
LP_AGREEMENT = 1e-3


def require_lp_agreement(result: DiscountedResult, scale: float, what: str) -> None:
    """An :class:`~ltlmdp.errors.InconsistencyError` unless the LP's values of *result*
    (``method="lp"``) agree with the policy iteration that polished them within
    :data:`LP_AGREEMENT` x *scale* (the one rule of synth's pairs and the checker's
    discounted rewards); *what* names the problem in the message."""
    if result.method == "lp" and not result.lp_value_gap <= LP_AGREEMENT * scale:
        raise InconsistencyError(
            f"the LP ({result.solver}) and policy iteration disagree on {what}: the LP's optimal "
            f"values differ from the exact optimum by {result.lp_value_gap:.6g}, more than "
            f"{LP_AGREEMENT:g} x {scale:.6g}")


def _certified(mdp: MDP, w: np.ndarray, wc: np.ndarray | None, gamma: float, values: np.ndarray,
               policy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(values, lower, upper)`` of the maximal discounted reward, certified by
    :func:`checker.reach._certify` on ``x = max_c (b_c + gamma P_c x)`` around *values*
    and the policy *policy* (a choice per state).

    That certification's checks bound their rounding for nonnegative rows, so the rewards
    are shifted first: ``b' = b + s`` with ``s`` a power of two at least ``-min b`` (0 for
    nonnegative rewards), whose optimum is the optimum plus ``s / (1 - gamma)`` under the
    same policies; the rounding of ``b'`` (at most half a unit in the last place of each
    entry, which moves the optimum by at most that over ``1 - gamma``) and of removing the
    shift again widen the bounds. The rows are scaled by a power of two to a largest
    reward of 1 (exactly); each row's value counts two roundings per transition (``gamma
    p`` and its product) and the reward's two terms."""
    from checker.reach import _certify, _row_sums, _System

    cs = mdp.choice_state
    b = w[cs] if wc is None else w[cs] + wc
    low = float(np.min(b, initial=0.0))
    shift = 0.0 if low >= 0.0 else 2.0 ** math.ceil(math.log2(-low))
    bs = b + shift if shift else b
    top = float(np.max(bs, initial=0.0))
    unit = 2.0 ** math.ceil(math.log2(top)) if top > 0 else 1.0
    one_minus = 1.0 - gamma          # (exact for gamma in [1/2, 1]; rounded otherwise)
    lift = shift / one_minus if shift else 0.0
    system = _System(bs / unit, (gamma * mdp.matrix).tocsr(), cs,
                     mdp.row_starts[:-1].astype(np.int64))
    terms = 2 * np.diff(system.P.indptr).astype(np.int64) + 2
    sums = _row_sums(mdp, np.arange(mdp.n_choices))
    u = (np.asarray(values, dtype=np.float64) + lift) / unit
    _delta, lo, hi = _certify(system, u, np.asarray(policy), minimize=False,
                              bounds=(0.0, math.inf), terms=terms, sums=sums)
    v, lo, hi = u * unit - lift, lo * unit, hi * unit
    if shift:
        # b' is within 2^-53 |b'| of b + s (each entry), the optimum within that over
        # 1 - gamma; the shift's lift rounds within 2^-53 of itself (and 1 - gamma within
        # 2^-53 when gamma < 1/2), its subtraction within 2^-53 of the result
        u53 = 2.0 ** -52
        slack = u53 * top / one_minus + 4 * u53 * lift
        lo = lo - lift
        hi = hi - lift
        slack = slack + u53 * np.maximum(np.abs(lo), np.abs(hi))
        lo, hi = np.nextafter(lo - slack, -np.inf), np.nextafter(hi + slack, np.inf)
        v = np.clip(v, lo, hi)
    return v, lo, hi


def discounted_value(mdp: MDP, state_rewards: np.ndarray, action_rewards: np.ndarray | None,
                     gamma: float, *, minimize: bool = False, solver: str = "auto"):
    """The maximal (or minimal) expected discounted reward ``sum_i gamma^i r_i`` at every
    state (Storm's ``Cdiscount=g``, PRISM's ``C{discount=g}``), the reward of step ``i``
    being the state reward of the state left plus the action reward of the choice taken.

    Solved by :func:`solve_discounted` with ``method="lp"`` (the design's main solver:
    the LP, then policy iteration started from its greedy policy), cross-checked: the
    LP's values and the policy iteration's may not differ by more than
    :data:`LP_AGREEMENT` of the scale (:func:`require_lp_agreement`) (an :class:`~ltlmdp.errors.InconsistencyError`
    otherwise), and certified by the reachability engine's certification
    (:func:`_certified`: :func:`checker.reach._certify` on ``x = max_c (r_c + gamma P_c
    x)``, the rewards shifted to be nonnegative and scaled by a power of two): a lower
    bound that is a sub-fixpoint of the last policy's operator and an upper bound that
    is a pre-fixpoint of the Bellman operator, both checked with their rounding, so the
    optimum lies between them. The minimum is minus the maximum of the
    negated rewards. When the LP solver gives no answer, policy iteration alone does
    (and the method says so).

    Returns ``(RewardResult, method)``: *method* is ``"lp:SOLVER+pi"`` or ``"pi"``.
    """
    from checker.reach import _certify, _System
    from checker.rewards import RewardResult

    sign = -1.0 if minimize else 1.0
    w = sign * np.asarray(state_rewards, dtype=np.float64)
    wc = None if action_rewards is None else sign * np.asarray(action_rewards, dtype=np.float64)
    r = solve_discounted(mdp, w, gamma, method="lp", solver=solver, choice_rewards=wc)
    scale = _scale(_magnitude(mdp, w, _choice_rewards(mdp, wc)), float(gamma))
    if r.ok:
        require_lp_agreement(r, scale, "a discounted reward")
        how = f"lp:{r.solver}+pi"
    else:
        logger.warning("the LP solver gave no answer (%s); policy iteration alone", r.status)
        r = solve_discounted(mdp, w, gamma, method="pi", choice_rewards=wc)
        if not r.ok:
            raise SolverError(f"policy iteration on a discounted reward ended with {r.status}")
        how = "pi"
    v, lo, hi = _certified(mdp, w, wc, float(gamma), np.asarray(r.values), np.asarray(r.policy))
    cs = mdp.choice_state
    b = w[cs] if wc is None else w[cs] + wc
    if sign < 0:
        v, lo, hi = -v, -hi, -lo
    if np.all(sign * b >= 0.0):        # non-negative rewards: non-negative values
        v, lo = np.maximum(v, 0.0), np.maximum(lo, 0.0)
    finite = np.isfinite(lo) & np.isfinite(hi)
    if not finite.all():
        logger.warning("could not certify the discounted values; reporting infinite bounds")
    for a in (v, lo, hi):
        a.setflags(write=False)
    d = float(np.max(np.maximum(v - lo, hi - v), initial=0.0)) if finite.all() else math.inf
    res = RewardResult(v, lo, hi, np.zeros(mdp.n_states, dtype=bool), how, int(r.iterations), d)
    return res, how
