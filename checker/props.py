"""Checking PRISM properties (:mod:`ltlmdp.prism.props`) on a model.

:func:`check_properties` takes properties resolved against a model and returns one
:class:`PropertyResult` per property. A property is evaluated as PRISM defines it:
its value is a vector over states, and a filter (written, or the default one PRISM
adds: ``forall`` over the initial states for a Boolean property, ``state`` -- or
``range`` with several initial states -- for a number) turns it into one value.

A ``P`` operator is computed, for the states the filter needs, by one of:

- *reachability* -- a path formula ``a U b``, ``F b``, ``G b``, ``a W b``, ``a R b``
  or ``X b`` of state formulas (and negations of them): the model with the states
  outside ``a`` or in ``b`` made absorbing, then the reachability engine
  :func:`checker.reach.reachability` of ``b`` (maximum or minimum);
  with fairness, ``Pmin`` is one minus the maximal probability of reaching the states
  that cannot reach ``b``;
- *bounded* -- one step-bounded operator of state formulas
  (:func:`checker.bounded.bounded_until`, value iteration for any bound);
- *ltl* -- any other path formula: translated to LTL (step bounds expanded into
  nested ``X``), the product from the states asked for with the automaton
  :func:`checker.automaton.choose_automaton` chooses (the smallest product bound),
  then the maximal probability of reaching its accepting end components
  (:func:`~checker.maxprob.accepting_ecs`, :func:`checker.reach.reachability`: the
  engine and method choice of ``ltlmdp check --ltl``);
  ``Pmin(φ) = 1 - Pmax(¬φ)``.

``E [ φ ]`` and ``A [ φ ]`` are graph questions on the same product
(:func:`checker.maxprob.exists_accepting_path`; ``A [ φ ] = !E [ !φ ]``). A state
operator nested in a path formula, or in a state formula, is checked first at every
state (:meth:`PropertyChecker._mask`) and stands as a label in the formula around it.

``P=?`` needs a DTMC; on an MDP ``P>=p`` and ``P>p`` compare ``Pmin``, ``P<=p``
and ``P<p`` compare ``Pmax`` (the bound holds under every scheduler). A comparison
is decided from the sound bounds of the probability; one that the bounds cannot
decide is an error, never a guess. With ``fair=True`` (PRISM's ``-fair``) only
fair schedulers of an MDP count: a product state set is accepting when it is
closed under every choice, as PRISM computes it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from ltlmdp.errors import InconsistencyError, LtlmdpError
from ltlmdp.mdp import MDP
from ltlmdp.prism import ast
from ltlmdp.prism.props import (PropertyError, Resolved, bound_interval, is_propositional,
                                is_state_formula, path_to_ltl, state_values)
from ltlmdp.product import DEFAULT_PRODUCT_LIMIT

__all__ = ["PropertyResult", "check_properties", "PropertyChecker", "json_number", "INFINITY"]


@dataclass
class PropertyResult:
    """The outcome of one property.

    ``value`` is a number, ``True``/``False``, ``[min, max]`` for a range over
    several states, or a list of ``[state, value]`` for ``print``/``argmin``-like
    filters; ``bounds`` are sound bounds ``[lo, hi]`` on a numeric value (on the
    probability compared, for a Boolean ``P~p`` at one state), None when not known;
    ``error`` says why a property could not be checked (``not_supported``: a
    construct not implemented). ``method`` names how its ``P`` operators were
    computed (``"reachability"``, ``"bounded"``, ``"ltl"``, ``"propositional"``; ``"graph"``
    for ``E`` and ``A``; the reward routes, :mod:`checker.rewards`).
    """

    name: str | None
    text: str
    kind: str
    type: str
    value: Any = None
    bounds: list[float] | None = None
    seconds: float = 0.0
    error: str | None = None
    not_supported: bool = False
    states: int = 0
    filter: str | None = None
    method: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        out: dict[str, Any] = {"name": self.name, "text": self.text}
        if self.error is not None:
            out["error"] = self.error
            out["not_supported"] = self.not_supported
            return out
        out.update({"kind": self.kind, "value": json_number(self.value),
                    "bounds": json_number(self.bounds), "seconds": self.seconds,
                    "filter": self.filter, "states": self.states, "method": self.method})
        return out


#: how ``--json`` writes an infinite value (JSON has no number for it; PRISM prints it so)
INFINITY = "Infinity"


def json_number(x: Any) -> Any:
    """*x* (a value, bounds, a range, a list of ``[state, value]``) with every infinite
    float as the string ``"Infinity"`` (``"-Infinity"``), the representation of
    ``--json`` (``docs/properties.md``)."""
    if isinstance(x, float) and not math.isfinite(x):
        return INFINITY if x > 0 else "-" + INFINITY if x < 0 else "NaN"
    if isinstance(x, list):
        return [json_number(y) for y in x]
    return x


@dataclass
class _Val:
    """Values at a list of states; ``lo``/``hi`` bound numeric values (None: unknown);
    ``prob`` keeps the probability a Boolean ``P~p`` compared (value, lo, hi)."""

    v: np.ndarray
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None
    prob: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


def _derived(model: MDP, *, labels: dict[str, np.ndarray] | None = None,
             initial_states: np.ndarray | None = None) -> MDP:
    """*model* with extra labels and other initial states; its cached arrays are kept."""
    kw: dict[str, Any] = {}
    if labels:
        lab = dict(model.labels)
        for k, v in labels.items():
            arr = np.ascontiguousarray(v, dtype=bool)
            arr.setflags(write=False)
            lab[k] = arr
        kw["labels"] = MappingProxyType(lab)
    if initial_states is not None:
        init = np.ascontiguousarray(initial_states, dtype=np.int64)
        init.setflags(write=False)
        kw["initial_states"] = init
        kw["initial"] = int(init[0])
    out = replace(model, **kw)
    for name in ("matrix", "choice_state", "transition_source", "transition_state"):
        if name in model.__dict__:
            out.__dict__[name] = model.__dict__[name]
    return out


def _already_absorbing(model: MDP, zs: np.ndarray) -> bool:
    """Whether each state of *zs* has one choice whose one transition is a self-loop (a
    PRISM model built without expanding the states that decide its properties): then
    :func:`absorbing` returns the model itself instead of a copy."""
    rs, ip = model.row_starts, model.indptr
    if not np.all(rs[zs + 1] - rs[zs] == 1):
        return False
    ch = rs[zs]
    return bool(np.all(ip[ch + 1] - ip[ch] == 1) and np.all(model.succ[ip[ch]] == zs))


def absorbing(model: MDP, states: np.ndarray) -> MDP:
    """*model* with every state of the mask *states* given one self-loop choice instead
    of its choices (labels are not kept; *model* itself when those states are absorbing
    already)."""
    from ltlmdp.mdp import _add_selfloops

    z = np.asarray(states, dtype=bool)
    if not z.any() or _already_absorbing(model, np.flatnonzero(z)):
        return model
    kept = ~z[model.choice_state]
    counts = np.diff(model.row_starts)
    row_starts = np.concatenate([[0], np.cumsum(np.where(z, 0, counts))]).astype(np.int64)
    lengths = np.diff(model.indptr)[kept]
    indptr = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    tkeep = kept[model.transition_source]
    rs, ip, succ, prob, act, names = _add_selfloops(
        np.flatnonzero(z), row_starts, indptr, model.succ[tkeep], model.prob[tkeep],
        model.choice_action[kept], model.action_names)
    return MDP.from_trusted_arrays(rs, ip, succ, prob, act, names, initial=model.initial,
                                   kind=model.kind, initial_states=model.initial_states)


def _check_vector(v: np.ndarray, lo: np.ndarray, hi: np.ndarray, what: str) -> None:
    if not (np.all(lo >= 0.0) and np.all(hi <= 1.0) and np.all(lo <= v) and np.all(v <= hi)):
        bad = int(np.flatnonzero(~((lo >= 0) & (hi <= 1) & (lo <= v) & (v <= hi)))[0])
        raise InconsistencyError(f"the bounds of {what} cross at state {bad}: lower {lo[bad]!r}, "
                                 f"value {v[bad]!r}, upper {hi[bad]!r}")


def _check_reward_vector(v: np.ndarray, lo: np.ndarray, hi: np.ndarray, what: str, *,
                         negative: bool = False) -> None:
    """The bounds of an expected reward contain its value (and are not negative, unless
    the rewards may be); a contradiction is an :class:`InconsistencyError`."""
    ok = (lo <= v) & (v <= hi) & ~np.isnan(v)
    if not negative:
        ok &= lo >= 0.0
    if not np.all(ok):
        bad = int(np.flatnonzero(~ok)[0])
        raise InconsistencyError(f"the bounds of {what} cross at state {bad}: lower {lo[bad]!r}, "
                                 f"value {v[bad]!r}, upper {hi[bad]!r}")


class PropertyChecker:
    """Evaluates resolved properties on one model, sharing work between them (state
    formulas, reachability vectors, products)."""

    def __init__(self, model: MDP, *, fair: bool = False, limit: int = DEFAULT_PRODUCT_LIMIT,
                 status: Callable[[str], None] | None = None) -> None:
        self.model = model
        self.fair = fair and model.kind == "mdp"
        self.limit = limit
        self.status = status or (lambda text: None)
        self._masks: dict[str, np.ndarray] = {}
        self._formula_masks: dict[str, np.ndarray] = {}
        self._until: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._ltl: dict[tuple, Any] = {}
        self._rewards: dict[tuple, tuple[tuple[np.ndarray, np.ndarray, np.ndarray], str]] = {}
        self._methods: list[str] = []
        self._order: np.ndarray | None = None

    # ---------------------------------------------------------------- entry
    def check(self, r: Resolved) -> PropertyResult:
        res = PropertyResult(r.name, r.text, r.kind, r.type)
        if r.error is not None:
            res.error, res.not_supported = r.error, r.not_supported
            return res
        t0 = time.perf_counter()
        self._methods = []
        try:
            top = r.expr
            assert isinstance(top, ast.FilterOp)
            value, bounds, n_states = self._top_filter(top)
        except PropertyError as exc:
            res.error, res.not_supported = exc.message, exc.not_supported
            res.seconds = time.perf_counter() - t0
            return res
        except InconsistencyError:
            raise
        except LtlmdpError as exc:   # a limit met while checking this property
            res.error = str(exc)
            res.seconds = time.perf_counter() - t0
            return res
        res.value, res.bounds, res.states = value, bounds, n_states
        res.filter = top.op
        res.method = sorted(set(self._methods))
        res.seconds = time.perf_counter() - t0
        return res

    # -------------------------------------------------------------- filters
    def _filter_states(self, f: ast.FilterOp) -> np.ndarray:
        if f.states is None:
            return np.arange(self.model.n_states)
        mask = self._eval(f.states, np.arange(self.model.n_states)).v.astype(bool)
        return np.flatnonzero(mask)

    def _top_filter(self, f: ast.FilterOp) -> tuple[Any, list[float] | None, int]:
        states = self._filter_states(f)
        return self._apply_filter(f, states)

    def _apply_filter(self, f: ast.FilterOp, states: np.ndarray) -> tuple[Any, list[float] | None, int]:
        op = f.op
        if len(states) == 0:
            raise PropertyError(f"filter({op}, ...): no state satisfies {str(f.states)!r}")
        if op == "state" and len(states) != 1:
            raise PropertyError(f"filter(state, ...) needs exactly one state, but "
                                f"{str(f.states)!r} holds in {len(states):,}")
        if op == "first":
            states = states[[self._first(states)]]
        val = self._eval(f.operand, states)
        v = val.v
        k = len(states)

        def num(x) -> float | int:
            x = x.item() if isinstance(x, np.generic) else x
            return x if isinstance(x, (int, bool)) else float(x)

        def bnd(lo, hi) -> list[float] | None:
            return None if lo is None else [float(lo), float(hi)]

        if op in ("state", "first"):
            if v.dtype == bool:
                b = bnd(val.prob[1][0], val.prob[2][0]) if val.prob is not None else None
                return bool(v[0]), b, k
            return num(v[0]), bnd(None if val.lo is None else val.lo[0],
                                  None if val.hi is None else val.hi[0]), k
        if op in ("forall", "exists"):
            out = bool(v.all() if op == "forall" else v.any())
            b = None
            if val.prob is not None and k == 1:
                b = bnd(val.prob[1][0], val.prob[2][0])
            return out, b, k
        if op == "count":
            return int(np.count_nonzero(v)), None, k
        if op in ("min", "max"):
            red = np.min if op == "min" else np.max
            return num(red(v)), (None if val.lo is None else [float(red(val.lo)), float(red(val.hi))]), k
        if op in ("sum", "avg"):
            red = np.sum if op == "sum" else np.mean
            return num(red(v)), (None if val.lo is None else [float(red(val.lo)), float(red(val.hi))]), k
        if op == "range":
            b = None if val.lo is None else [float(np.min(val.lo)), float(np.max(val.hi))]
            return [num(np.min(v)), num(np.max(v))], b, k
        if op in ("argmin", "argmax"):
            target = np.min(v) if op == "argmin" else np.max(v)
            return [int(s) for s in states[v == target]], None, k
        if op in ("print", "printall"):
            keep = np.ones(k, dtype=bool) if op == "printall" else (v != 0)
            return [[int(s), num(x)] for s, x in zip(states[keep], v[keep])], None, k
        raise PropertyError(f"filter operator {op!r} is not supported", not_supported=True)

    def _first(self, states: np.ndarray) -> int:
        """Position in *states* of PRISM's first state: the smallest valuation in
        lexicographic order of the variables (the lowest index without valuations)."""
        val = self.model.valuations
        if val is None or len(states) == 1:
            return int(np.argmin(states))
        rows = val.values[states]
        order = np.lexsort(tuple(rows[:, i] for i in range(rows.shape[1] - 1, -1, -1)))
        return int(order[0])

    # ----------------------------------------------------------- expressions
    def _eval(self, e: ast.Expr, states: np.ndarray) -> _Val:
        if is_propositional(e):
            key = str(e)
            if len(states) == self.model.n_states:
                if key not in self._masks:
                    self._masks[key] = state_values(self.model, e)
                return _Val(self._masks[key])
            if key in self._masks:
                return _Val(self._masks[key][states])
            return _Val(state_values(self.model, e, states))
        if isinstance(e, ast.ProbOp):
            return self._prob(e, states)
        if isinstance(e, ast.RewardOp):
            return self._reward(e, states)
        if isinstance(e, ast.LongRunOp):
            return self._long_run(e, states)
        if isinstance(e, ast.PathQuant):
            return self._quantified(e, states)
        if isinstance(e, ast.FilterOp):
            value, bounds, _ = self._apply_filter(e, self._filter_states(e))
            if isinstance(value, list):
                raise PropertyError(f"filter({e.op}, ...) gives no single value and cannot be "
                                    "used inside an expression")
            k = len(states)
            v = np.full(k, value)
            if bounds is None or isinstance(value, bool):
                return _Val(v)
            return _Val(v, np.full(k, bounds[0]), np.full(k, bounds[1]))
        # an expression over values computed here: placeholders for them
        extra: dict[str, tuple[str, np.ndarray]] = {}
        intervals: dict[str, tuple[np.ndarray, np.ndarray]] = {}

        def leaf(node: ast.Expr) -> ast.Expr:
            if isinstance(node, (ast.ProbOp, ast.RewardOp, ast.LongRunOp, ast.PathQuant,
                                 ast.FilterOp)):
                val = self._eval(node, states)
                name = f"\x02{len(extra)}"
                typ = "bool" if val.v.dtype == bool else (
                    "int" if np.issubdtype(val.v.dtype, np.integer) else "double")
                extra[name] = (typ, val.v)
                if val.lo is not None:
                    intervals[name] = (val.lo, val.hi)
                return ast.Ident(name, node.pos)
            kids = ast.children(node)
            if not kids or is_propositional(node):
                return node
            return ast.rebuild(node, tuple(leaf(k) for k in kids))

        held = leaf(e)
        v = state_values(self.model, held, states, extra)
        if not intervals:
            return _Val(v)
        # bounds: the expression at the placeholders' lower and upper bounds, valid when
        # it is monotone in the one uncertain value (sums and products with constants)
        if len(intervals) != 1 or not _monotone(held, next(iter(intervals))):
            if v.dtype == bool:
                raise PropertyError("a comparison of computed probabilities that their bounds "
                                    "cannot decide")
            return _Val(v)
        name = next(iter(intervals))
        lo_in, hi_in = intervals[name]
        at_lo = state_values(self.model, held, states, {**extra, name: ("double", lo_in)})
        at_hi = state_values(self.model, held, states, {**extra, name: ("double", hi_in)})
        if v.dtype == bool:
            if not (np.array_equal(at_lo, v) and np.array_equal(at_hi, v)):
                raise PropertyError("the bounds of a computed probability cannot decide "
                                    f"{str(e)!r}")
            return _Val(v)
        return _Val(v, np.minimum(at_lo, at_hi), np.maximum(at_lo, at_hi))

    # ------------------------------------------------- R, T and S operators
    def _minimize(self, word: str, query: str) -> bool:
        """Whether an operator's query asks for the minimum (``=?`` needs a DTMC)."""
        if query == "=?" and self.model.kind == "mdp":
            raise PropertyError(f"{word}=? needs a DTMC, but the model is an MDP (write "
                                f"{word}max=? or {word}min=?)")
        if query in ("min=?", "max=?"):
            return query == "min=?"
        return query in (">=", ">")  # ~r holds under every scheduler: the minimum compared

    def _reward(self, op: ast.RewardOp, states: np.ndarray) -> _Val:
        word = "T" if op.op == "T" else "R"
        minimize = self._minimize(word, op.query)
        v, lo, hi = self._reward_vectors(op, minimize and self.model.kind == "mdp")
        return _compared(word, op.query, op.bound, v[states], lo[states], hi[states], states,
                         "expected reward" if word == "R" else "expected time", self._state_name)

    def _reward_vectors(self, op: ast.RewardOp, minimize: bool
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The optimal value of an ``R`` or ``T`` operator at every state, with bounds."""
        import checker.rewards as rw

        m, path = self.model, op.path
        name = None if op.reward is None else op.reward.name  # type: ignore[attr-defined]
        steps = None if path.steps is None else int(path.steps.value)  # type: ignore[attr-defined]
        g = None if path.discount is None else float(path.discount.value)  # type: ignore[attr-defined]
        target = self._mask(path.target) if path.op == "F" else None
        key = (op.op, name, path.op, steps, g, minimize,
               None if target is None else target.tobytes())
        if key in self._rewards:
            out, method = self._rewards[key]
            self._methods.append(method)
            return out
        self.status(f"expected reward ({path.op})")
        if op.op == "T":
            r = np.ones(m.n_choices)
        elif path.op == "I":
            r = rw.state_rewards(m, name)
        else:
            r = rw.choice_rewards(m, name)
        if (path.op == "F" or (path.op == "C" and steps is None and g is None)) and np.any(r < 0):
            raise PropertyError(f'reward structure "{name}" has negative rewards (supported for '
                                "I=k, C<=k and the discounted rewards)")
        if path.op == "F":
            res = rw.reachability_reward(m, target, r, minimize=minimize)
            kind = "expected-time" if op.op == "T" else "reward-reachability"
        elif path.op == "I":
            res, kind = rw.instantaneous_reward(m, r, steps, minimize=minimize), "reward-instantaneous"
        elif path.op == "C" and steps is not None:
            res = rw.cumulative_reward(m, r, steps, minimize=minimize, discount=g)
            kind = "reward-cumulative" + ("-discounted" if g is not None else "")
        elif path.op == "C" and g is not None:
            from checker.discounted import discounted_value

            self.status(f"discounted reward ({m.n_states:,} states)")
            res, how = discounted_value(m, rw.state_rewards(m, name), np.asarray(
                m.action_rewards[name], dtype=np.float64) if name in m.action_rewards else None,
                g, minimize=minimize)
            kind = f"reward-discounted:{how}"
        elif path.op == "C":
            res, kind = rw.total_reward(m, r, minimize=minimize), "reward-total"
        else:   # S: the long-run average reward
            v, lo, hi = self._long_run_average(rw.state_rewards(m, name),
                                               np.asarray(m.action_rewards[name], dtype=np.float64)
                                               if name in m.action_rewards else None, minimize)
            self._rewards[key] = ((v, lo, hi), "reward-long-run")
            self._methods.append("reward-long-run")
            return v, lo, hi
        if res.method not in ("steps",) and not kind.startswith("reward-discounted"):
            kind += f":{res.method}"
        out = (np.asarray(res.values), np.asarray(res.lower), np.asarray(res.upper))
        _check_reward_vector(*out, f"{op.op}[{path}]", negative=bool(np.any(r < 0)))
        self._rewards[key] = (out, kind)
        self._methods.append(kind)
        return out

    def _long_run(self, op: ast.LongRunOp, states: np.ndarray) -> _Val:
        """``S`` and ``LRA`` of a state formula: the long-run average of its indicator."""
        minimize = self._minimize(op.op, op.query) and self.model.kind == "mdp"
        phi = self._mask(op.operand).astype(np.float64)
        key = ("LRA", phi.tobytes(), minimize)
        if key in self._rewards:
            (v, lo, hi), _ = self._rewards[key]
        else:
            v, lo, hi = self._long_run_average(phi, None, minimize)
            self._rewards[key] = ((v, lo, hi), "long-run")
        self._methods.append("long-run")
        return _compared(op.op, op.query, op.bound, v[states], lo[states], hi[states], states,
                         "long-run probability", self._state_name)

    def _long_run_average(self, state_reward: np.ndarray | None,
                          choice_reward: np.ndarray | None, minimize: bool
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The long-run average reward (:func:`checker.longrun.long_run_average`)."""
        try:
            from checker.longrun import long_run_average
        except ImportError:
            raise PropertyError("long-run averages (S, LRA) need checker.longrun, which is not "
                                "installed", not_supported=True) from None
        self.status("long-run average")
        v, lo, hi = long_run_average(self.model, state_reward, choice_reward, minimize=minimize)
        out = (np.asarray(v, dtype=np.float64), np.asarray(lo, dtype=np.float64),
               np.asarray(hi, dtype=np.float64))
        _check_reward_vector(*out, "a long-run average",
                             negative=state_reward is not None and bool(np.any(state_reward < 0)))
        return out

    def _reward_bounded(self, t: ast.Temporal, ops: list[np.ndarray], minimize: bool,
                        states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``a U^{rew{"r"}~d} b`` and ``F^{rew{"r"}~d} b``
        (:func:`checker.reward_bounded.reward_bounded_reachability`)."""
        import checker.rewards as rw

        try:
            from checker.reward_bounded import reward_bounded_reachability
        except ImportError:
            raise PropertyError("reward-bounded reachability needs checker.reward_bounded, which "
                                "is not installed", not_supported=True) from None
        if self.fair:
            raise PropertyError("reward bounds with --fair", not_supported=True)
        b = t.bound
        name = b.reward.name  # type: ignore[union-attr]
        r = rw.choice_rewards(self.model, name)
        if np.any(r < 0) or not np.all(r == np.floor(r)):
            raise PropertyError(f'the reward bound of {t.op}{b} needs non-negative integer rewards, '
                                f'but reward structure "{name}" has others')
        d = float(b.low.value)  # type: ignore[attr-defined]
        # with integer rewards: acc <= d iff acc <= floor(d), acc < d iff acc < ceil(d), ...
        bound = math.floor(d) if b.op in ("<=", ">") else math.ceil(d)
        if t.op == "F":
            left, target = np.ones(self.model.n_states, dtype=bool), ops[0]
        else:
            left, target = ops
        opt = minimize and self.model.kind == "mdp"
        key = ("rewbound", name, b.op, bound, opt, left.tobytes(), target.tobytes())
        if key not in self._rewards:
            self.status(f"reward-bounded reachability ({t.op}{b})")
            v, lo, hi = reward_bounded_reachability(self.model, left, target,
                                                    r.astype(np.int64), int(bound), b.op,
                                                    minimize=opt)
            out = (np.asarray(v, dtype=np.float64), np.asarray(lo, dtype=np.float64),
                   np.asarray(hi, dtype=np.float64))
            _check_vector(*out, f"P[{t}]")
            self._rewards[key] = (out, "reward-bounded")
        self._methods.append("reward-bounded")
        v, lo, hi = self._rewards[key][0]
        return v[states], lo[states], hi[states]

    # ---------------------------------------------------------- P operators
    def _prob(self, op: ast.ProbOp, states: np.ndarray) -> _Val:
        m = self.model
        if op.query == "=?" and m.kind == "mdp":
            raise PropertyError("P=? needs a DTMC, but the model is an MDP (write Pmax=? or "
                                "Pmin=?)")
        if op.query in ("min=?", "max=?"):
            minimize = op.query == "min=?"
        elif op.query in (">=", ">"):
            minimize = True      # P>=p holds under every scheduler iff Pmin >= p
        else:
            minimize = False     # P<=p and P=? (a DTMC: min and max agree)
        v, lo, hi = self._path(op.path, minimize, states)
        return _compared("P", op.query, op.bound, v, lo, hi, states, "probability",
                         self._state_name)

    def _state_name(self, s: int) -> str:
        """``state 3`` and, if known, its valuation (``state 3 [s=1 & d=0]``)."""
        val = self.model.valuations
        return f"state {s}" if val is None else f"state {s} {val.text(s)}"

    def _path(self, path: ast.Expr, minimize: bool, states: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Optimal probability of *path* at *states*: (values, lower, upper)."""
        neg = False
        while isinstance(path, ast.Unary) and path.op == "!":
            path, neg, minimize = path.operand, not neg, not minimize
        if self.model.kind == "dtmc":
            minimize = False
        if is_state_formula(path):
            self._methods.append("propositional")
            v = self._eval(path, states).v.astype(np.float64)
            out = (v, v.copy(), v.copy())
        elif isinstance(path, ast.Temporal) and all(is_state_formula(x) for x in path.operands):
            out = self._simple(path, minimize, states)
        else:
            out = self._ltl_path(path, minimize, states)
        if neg:
            v, lo, hi = out
            out = (1.0 - v, 1.0 - hi, 1.0 - lo)
        return out

    def _mask(self, e: ast.Expr) -> np.ndarray:
        """The Boolean state formula *e* at every state (a nested ``P~p``, ``E`` ... is
        checked at every state once: the label that replaces it in the formula around it)."""
        key = str(e)
        if key not in self._formula_masks:
            self._formula_masks[key] = self._eval(e, np.arange(self.model.n_states)).v.astype(bool)
        return self._formula_masks[key]

    def _simple(self, t: ast.Temporal, minimize: bool, states: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One temporal operator over state formulas: reachability or value iteration."""
        from checker.bounded import bounded_until, next_probability

        n = self.model.n_states
        ops = [self._mask(x) for x in t.operands]
        if t.bound is not None and t.bound.rewarded:
            return self._reward_bounded(t, ops, minimize, states)
        iv = bound_interval(t)
        if t.op == "X":
            self._methods.append("bounded")
            r = next_probability(self.model, ops[0], minimize=minimize)
            return r.values[states], r.lower[states], r.upper[states]
        neg = False
        if t.op == "F":
            a, b = np.ones(n, dtype=bool), ops[0]
        elif t.op == "G":          # G b = !(F !b)
            a, b, neg = np.ones(n, dtype=bool), ~ops[0], True
        elif t.op == "U":
            a, b = ops
        elif t.op == "R":          # a R b = !(!a U !b)
            a, b, neg = ~ops[0], ~ops[1], True
        else:                      # a W b = !((a & !b) U (!a & !b))
            a, b, neg = ops[0] & ~ops[1], ~ops[0] & ~ops[1], True
        opt = minimize != neg
        if self.model.kind == "dtmc":
            opt = False
        if iv is None:
            self._methods.append("reachability")
            v, lo, hi = self._until_vectors(a, b, opt)
        else:
            self._methods.append("bounded")
            low, high = iv
            tail = self._until_vectors(a, b, opt) if high is None else None
            r = bounded_until(self.model, a, b, low, high, minimize=opt, tail=tail)
            v, lo, hi = r.values, r.lower, r.upper
            _check_vector(v, lo, hi, f"P[{t}]")
        v, lo, hi = v[states], lo[states], hi[states]
        if neg:
            v, lo, hi = 1.0 - v, 1.0 - hi, 1.0 - lo
        return v, lo, hi

    def _until_vectors(self, a: np.ndarray, b: np.ndarray, minimize: bool
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pmax or Pmin of ``a U b`` at every state, with sound bounds."""
        from checker.graph import can_reach
        from checker.reach import reachability

        key = (a.tobytes(), b.tobytes(), minimize, self.fair)
        if key in self._until:
            return self._until[key]
        self.status("reachability")
        m = absorbing(self.model, ~a | b)
        if minimize and self.fair:
            # fair schedulers stay away from b forever only where b cannot be reached:
            # Pmin = 1 - Pmax(reach the states that cannot reach b)
            r = reachability(m, ~can_reach(m, b))
            out = (1.0 - np.asarray(r.values), 1.0 - np.asarray(r.upper), 1.0 - np.asarray(r.lower))
        else:
            r = reachability(m, b, minimize=minimize)
            out = (np.asarray(r.values), np.asarray(r.lower), np.asarray(r.upper))
        _check_vector(*out, "a reachability probability")
        self._until[key] = out
        return out

    def _ltl_formula(self, path: ast.Expr, negate: bool):
        """The LTL formula of *path* (negated with *negate*) and its atoms: the state
        formula each atom name stands for."""
        from ltlmdp.logic import ast as L

        atoms: dict[str, ast.Expr] = {}

        def name(e: ast.Expr) -> str:
            key = str(e).replace('"', "'")    # an atom name holds no double quote
            atoms[key] = e
            return key

        f = path_to_ltl(path, name)
        return (L.Not(f) if negate else f), atoms

    def _product(self, f, atoms: dict[str, ast.Expr], states: np.ndarray):
        """The product of the model, from *states* (its first ``len(states)`` states), with
        the automaton :func:`checker.automaton.choose_automaton` chooses for *f* (as
        ``ltlmdp check --ltl`` chooses); the atoms are the masks of their state formulas."""
        from ltlmdp.product import build_product

        from checker.automaton import choose_automaton

        self.status(f"translate {f}")
        labels = {k: self._mask(e) for k, e in atoms.items()}
        model = _derived(self.model, labels=labels, initial_states=states)
        aut = choose_automaton(model, f).automaton
        self.status(f"product ({model.n_states:,} states x {aut.n_states} automaton states)")
        prod = build_product(model, aut, limit=self.limit)
        if not np.array_equal(prod.state_mdp[:len(states)], states):
            raise InconsistencyError("the product's initial states are not the states asked for")
        return prod

    def _quantified(self, op: ast.PathQuant, states: np.ndarray) -> _Val:
        """``E [ phi ]``: some path from the state satisfies *phi*; ``A [ phi ]`` as
        ``!E [ !phi ]``. A graph question on the product (DTMC or MDP alike: every
        positive-probability transition of every choice is an edge), for every state asked
        for (:func:`checker.maxprob.exists_accepting_path`)."""
        from checker.maxprob import exists_accepting_path

        self._methods.append("graph")
        universal = op.op == "A"
        f, atoms = self._ltl_formula(op.path, universal)
        key = ("E", str(f), states.tobytes())
        if key not in self._ltl:
            prod = self._product(f, atoms, states)
            self.status(f"accepting cycles ({prod.n_states:,} product states)")
            self._ltl[key] = exists_accepting_path(prod)[:len(states)]
        some = self._ltl[key]
        return _Val(~some if universal else some.copy())

    def _ltl_path(self, path: ast.Expr, minimize: bool, states: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Any other path formula: LTL, product from *states*, accepting end components."""
        from checker.maxprob import accepting_ecs
        from checker.reach import reachability

        self._methods.append("ltl")
        f, atoms = self._ltl_formula(path, minimize)
        key = (str(f), self.fair, states.tobytes())
        if key in self._ltl:
            v, lo, hi = self._ltl[key]
        else:
            prod = self._product(f, atoms, states)
            k = len(states)
            self.status(f"accepting end components ({prod.n_states:,} product states)")
            acc = fair_accepting_states(prod) if self.fair else accepting_ecs(prod).states
            r = reachability(prod.mdp, acc)
            v = np.asarray(r.values[:k])
            lo = np.asarray(r.lower[:k])
            hi = np.asarray(r.upper[:k])
            _check_vector(v, lo, hi, f"P[{path}]")
            self._ltl[key] = (v, lo, hi)
        if minimize:
            return 1.0 - v, 1.0 - hi, 1.0 - lo
        return v, lo, hi


def _compared(word: str, rel: str, bound: ast.Expr | None, v: np.ndarray, lo: np.ndarray,
              hi: np.ndarray, states: np.ndarray, what: str,
              state_name: Callable[[int], str] = lambda s: f"state {s}") -> _Val:
    """The values, or with a *bound* (``P>=p``, ``R<r``, ...: *word* is the operator,
    *rel* the relation) whether each holds, decided from the sound bounds (``inf``
    included); bounds that do not decide it are the property's error, naming the first
    such state (*state_name*) when there are several."""
    if bound is None:
        return _Val(v, lo, hi)
    p = float(bound.value)  # type: ignore[attr-defined]
    holds = {">=": lo >= p, ">": lo > p, "<=": hi <= p, "<": hi < p}[rel]
    fails = {">=": hi < p, ">": hi <= p, "<=": lo > p, "<": lo >= p}[rel]
    undecided = ~(holds | fails)
    if undecided.any():
        i = int(np.flatnonzero(undecided)[0])
        where = "" if len(states) == 1 else f" at {state_name(int(states[i]))}"
        raise PropertyError(f"{word}{rel}{p!r}: the {what}{where} is {v[i]:.17g} within its "
                            f"bounds [{lo[i]:.17g}, {hi[i]:.17g}], which do not decide the "
                            "comparison (exact arithmetic would be needed)")
    return _Val(holds, prob=(v, lo, hi))


def _monotone(e: ast.Expr, name: str) -> bool:
    """Whether *e* is monotone in the identifier *name*: built from it with + and - and
    with * and / by expressions without it (and comparisons of such)."""
    def uses(x: ast.Expr) -> bool:
        return any(isinstance(n, ast.Ident) and n.name == name for n in ast.walk(x))

    def mono(x: ast.Expr) -> bool:
        if not uses(x):
            return True
        if isinstance(x, ast.Ident):
            return True
        if isinstance(x, ast.Unary) and x.op == "-":
            return mono(x.operand)
        if isinstance(x, ast.Binary):
            if x.op in ("+", "-"):
                return mono(x.left) and mono(x.right) and not (uses(x.left) and uses(x.right))
            if x.op == "*":
                return (not uses(x.left) and mono(x.right)) or (not uses(x.right) and mono(x.left))
            if x.op == "/":
                return not uses(x.right) and mono(x.left)
            if x.op in ("<", "<=", ">", ">=", "=", "!="):
                return mono(x.left) and mono(x.right) and not (uses(x.left) and uses(x.right))
        return False

    return mono(e)


def fair_accepting_states(product) -> np.ndarray:
    """The product states from which a fair scheduler satisfies the Rabin condition
    surely, as PRISM's fairness computes them.

    For each pair ``(Fin, Inf_1, ..., Inf_k)``: the states outside ``Fin`` that can
    reach every ``Inf_j`` (outside ``Fin``), less those from which some path (over any
    choice) leaves that set; under a fair scheduler every choice of a state visited
    infinitely often is taken infinitely often, so a run stays forever only in a set
    closed under every choice.
    """
    from checker.graph import can_reach

    mdp = product.mdp
    n = mdp.n_states
    out = np.zeros(n, dtype=bool)
    for pair in product.pairs:
        cand = ~pair.fin
        infs = pair.inf if pair.inf else (np.ones(n, dtype=bool),)
        for inf in infs:
            cand = cand & can_reach(mdp, inf & ~pair.fin)
        closed = cand & ~can_reach(mdp, ~cand)
        out |= closed
    return out


def check_properties(model: MDP, resolved: Sequence[Resolved], *, fair: bool = False,
                     limit: int = DEFAULT_PRODUCT_LIMIT,
                     status: Callable[[str], None] | None = None) -> list[PropertyResult]:
    """Check every resolved property on *model* (see the module docstring).

    Examples
    --------
    >>> from ltlmdp.io import example_path
    >>> from ltlmdp.prism import read_prism
    >>> from ltlmdp.prism.props import parse_properties, resolve
    >>> m = read_prism(example_path("dice.pm"))
    >>> pf = parse_properties('P=? [ F s=7 & d=6 ]; P>=0.1 [ F<=10 s=7 ]')
    >>> [(r.kind, round(r.value, 6) if not isinstance(r.value, bool) else r.value)
    ...  for r in check_properties(m, resolve(pf, m))]
    [('P', 0.166667), ('P>=0.1', True)]
    """
    checker = PropertyChecker(model, fair=fair, limit=limit, status=status)
    return [checker.check(r) for r in resolved]
