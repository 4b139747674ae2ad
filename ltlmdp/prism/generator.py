"""The state generator of a checked PRISM program, vectorised over batches of states.

:class:`PrismGenerator` implements :class:`ltlmdp.explore.StateGenerator`: the
explorer (:mod:`ltlmdp.explore`) hands it batches of encoded states, it hands back
their choices. For a batch:

1. every command's guard is decided: the top-level atoms comparing one variable of
   a small range with a constant (``x=3``, ``x<N``, ``b``) by one table lookup per
   variable for all commands at once, the rest of the guard compiled into numpy code
   (:mod:`ltlmdp.prism.compile`) and evaluated on the states the atoms allow;
2. on the states where a command is enabled, its probabilities and assignments are
   evaluated; probabilities are checked (finite, non-negative, summing to 1, not all
   0) and new values against their ranges, the error naming the command, the
   position and the state's valuation;
3. the choices: one per enabled unlabelled command, and for each action the product
   of the enabled commands of every module whose alphabet has it (probabilities
   multiply, each module writes its own variables); successors are the state's key
   with the written fields replaced (two masks per update and word);
4. a choice's action id names its action, or ``MODULE:LINE`` for an unlabelled command.

The blocks come in a fixed order: the unlabelled commands in program order, then the
actions in program order. Labels, state rewards and action rewards are compiled
expressions over the same columns.

``init ... endinit`` is solved without enumerating the box where it can be: its
top-level conjuncts over one variable narrow that variable's values, an equality
``x = e`` (``e`` without ``x``) computes ``x`` from the others, and the remaining
conjuncts are solved per group of variables they share (:func:`initial_valuations`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ltlmdp.errors import PrismError, StateLimitError
from ltlmdp.explore import Batch, ChoiceBlock, Encoding, Expansion, LenientFailure, Variable
from ltlmdp.mdp import ROW_SUM_TOLERANCE
from ltlmdp.prism import ast
from ltlmdp.prism.compile import Compiled, EvalError, compile_expr
from ltlmdp.prism.program import CheckedCommand, Program
from ltlmdp.util import concat_ranges

__all__ = ["PrismGenerator", "initial_valuations", "INIT_ENUMERATION_LIMIT"]

#: init...endinit tries at most this many valuations for one group of variables
INIT_ENUMERATION_LIMIT = 1 << 28
#: a variable's values are listed (to narrow them by its conjuncts) up to this many
_DOMAIN_LIMIT = 1 << 24
_STEP = 1 << 20


# ----------------------------------------------------------------- commands
@dataclass
class _Cmd:
    index: int             # in the generator's commands (the program's, copies merged)
    module: int
    action: int            # index into the program's actions, -1 for []
    name_id: int           # index into the generator's action names
    probs: list[Compiled]
    assigns: list[list[tuple[int, Compiled]]]
    clear: np.ndarray      # (n_updates, *tail) int64: the fields each update writes
    uses: tuple[int, ...]  # variables read by the probabilities and assignments
    source: CheckedCommand
    residual: Compiled | None   # the part of the guard the tables do not decide
    never: bool                 # the guard is false
    command: int                # its (first) index in the program's commands


_OPS = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
        "=": np.equal, "!=": np.not_equal}
_FLIP = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "=": "=", "!=": "!="}


def _atom(e: ast.Expr, var_index: dict[str, int]) -> tuple[int, str, int] | None:
    """``(variable, op, constant)`` if *e* compares one variable with a constant."""
    if isinstance(e, ast.Ident) and e.name in var_index:
        return var_index[e.name], "=", 1
    if isinstance(e, ast.Unary) and e.op == "!" and isinstance(e.operand, ast.Ident):
        return var_index[e.operand.name], "=", 0
    if isinstance(e, ast.Binary) and e.op in _FLIP:
        a, b, op = e.left, e.right, e.op
        if isinstance(a, ast.Literal) and isinstance(b, ast.Ident):
            a, b, op = b, a, _FLIP[op]
        if isinstance(a, ast.Ident) and isinstance(b, ast.Literal) and not isinstance(b.value, bool):
            return var_index[a.name], op, b.value
        if isinstance(a, ast.Ident) and isinstance(b, ast.Literal) and op in ("=", "!="):
            return var_index[a.name], op, int(b.value)
    return None


def _conjuncts(e: ast.Expr) -> list[ast.Expr]:
    """The top-level conjuncts of *e*, left to right."""
    out, stack = [], [e]
    while stack:
        x = stack.pop()
        if isinstance(x, ast.Binary) and x.op == "&":
            stack += [x.right, x.left]
        else:
            out.append(x)
    return out


def _split_guard(guard: ast.Expr, var_index: dict[str, int], small: Callable[[int], bool]
                 ) -> tuple[list[tuple[int, str, int]], ast.Expr | None]:
    """The top-level conjuncts of *guard* that compare one variable of a small range with a
    constant (``x=3``, ``x<N``, ``b``, ``!b``), and the rest of the guard (None: nothing left)."""
    atoms: list[tuple[int, str, int]] = []
    rest: list[ast.Expr] = []
    for e in _conjuncts(guard):
        atom = _atom(e, var_index)
        if atom is not None and small(atom[0]):
            atoms.append(atom)
        elif not (isinstance(e, ast.Literal) and e.value is True):
            rest.append(e)
    residual = None
    for e in rest:
        residual = e if residual is None else ast.Binary("&", residual, e, e.pos)
    return atoms, residual


class _GuardTables:
    """Every command's guard atoms (variable vs constant), decided for a whole batch at once.

    For each variable that occurs in an atom, a table maps each of its values to a
    bit set of the commands whose atoms on it the value satisfies (commands without
    an atom on it: always). A batch's states then get the bit set of the commands
    their atoms allow by one lookup and AND per variable, and the enabled
    (state, command) pairs come out of one ``unpackbits`` and ``nonzero``.
    """

    MAX_RANGE = 1 << 12

    def __init__(self, enc: Encoding, atoms: list[list[tuple[int, str, int]]],
                 never: list[bool]) -> None:
        n = len(atoms)
        self.n = n
        self.words = max(1, (n + 63) // 64)
        self.enc = enc
        full = np.full(self.words, np.uint64(0xFFFFFFFFFFFFFFFF))
        for c in range(n, self.words * 64):                  # bits past the last command
            full[c // 64] &= ~np.uint64(1 << (c % 64))
        for c, nev in enumerate(never):
            if nev:
                full[c // 64] &= ~np.uint64(1 << (c % 64))
        self.start = full
        self.tables: dict[int, np.ndarray] = {}
        for c, cons in enumerate(atoms):
            for var, op, k in cons:
                lo, hi = int(enc.low[var]), int(enc.high[var])
                t = self.tables.get(var)
                if t is None:
                    t = self.tables[var] = np.tile(np.full(self.words, np.uint64(0xFFFFFFFFFFFFFFFF)),
                                                   (hi - lo + 1, 1))
                values = np.arange(lo, hi + 1)
                fails = ~_OPS[op](values, k)
                t[fails, c // 64] &= ~np.uint64(1 << (c % 64))

    def enabled(self, batch: Batch) -> list[tuple[int, np.ndarray]]:
        """The commands whose atoms allow some batch state, in order, each with those
        states (batch indices, sorted)."""
        n_states = len(batch)
        bits = np.empty((n_states, self.words), dtype=np.uint64)
        bits[:] = self.start
        v = batch.columns
        for var, table in self.tables.items():
            bits &= table[v.raw(var)]
        by = bits.view(np.uint8)
        if np.count_nonzero(by) * 4 > n_states * ((self.n + 7) // 8):   # dense: unpack all
            flags = np.unpackbits(by, axis=1, bitorder="little")
            # command-major, so that nonzero lists each command's states in order
            cmd, state = np.nonzero(np.ascontiguousarray(flags[:, : self.n].T))
        else:       # sparse (guards on locations): the set bits of the bytes that have any
            b_state, b_index = np.nonzero(by)
            val = by[b_state, b_index]
            count = _POPCOUNT[val]
            pick = np.repeat(np.arange(len(val)), count)
            nth = np.arange(len(pick)) - np.repeat(np.cumsum(count) - count, count)
            cmd = b_index[pick] * 8 + _BIT_AT[val[pick], nth]
            # command-major; a stable sort keeps the states in order within a command
            order = np.argsort(cmd.astype(np.int16 if self.n < 1 << 15 else np.int64), kind="stable")
            cmd, state = cmd[order], b_state[pick][order]
        counts = np.bincount(cmd, minlength=self.n)
        ends = np.cumsum(counts)
        return [(c, state[ends[c] - counts[c]: ends[c]]) for c in np.flatnonzero(counts).tolist()]


#: per byte value, its number of set bits, and the positions of its set bits (lowest first)
_POPCOUNT = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1).sum(axis=1).astype(np.int64)
_BIT_AT = np.zeros((256, 8), dtype=np.int64)
for _b in range(256):
    _at = [k for k in range(8) if _b >> k & 1]
    _BIT_AT[_b, : len(_at)] = _at
del _b, _at


def _gather(v, uses: Sequence[int], idx: np.ndarray) -> list:
    """The columns *uses* of *v* at the states *idx* (the others None)."""
    out: list = [None] * len(v)
    for i in uses:
        out[i] = v[i][idx]
    return out


@dataclass
class _Flat:
    """See :meth:`PrismGenerator._flat_tables`."""

    nup: np.ndarray
    pbase: np.ndarray
    pstride: np.ndarray
    ppos: np.ndarray
    sbase: np.ndarray
    sstride: np.ndarray
    spos: np.ndarray
    cbase: np.ndarray
    P: np.ndarray | None
    S: np.ndarray | None
    C: np.ndarray | None


@dataclass
class _Enabled:
    """A command evaluated on a batch: where it is enabled, and each update's values."""

    states: np.ndarray     # batch indices, sorted
    prob: np.ndarray       # (n_updates, n) float64, or (n_updates, 1) if the same for all
    setbits: np.ndarray    # (n_updates, n or 1, *tail) int64: the written fields' new values


class PrismGenerator:
    """The :class:`~ltlmdp.explore.StateGenerator` of a checked :class:`Program`.

    Parameters
    ----------
    program :
        From :func:`ltlmdp.prism.program.check`.
    rewards :
        Whether to provide the program's reward structures.
    copy_of :
        Per command of the program, the index of an earlier labelled command it copies
        with another action (the same module, guard and updates), or its own index: the
        copies are one command of the generator, evaluated once per batch and taking
        part in each of their actions (None: no copies).
    """

    def __init__(self, program: Program, *, rewards: bool = True,
                 copy_of: Sequence[int] | None = None) -> None:
        self.p = program
        self.source = program.source
        self.kind = program.kind
        for v in program.variables:
            if (v.high - v.low).bit_length() > 62:
                raise program.error(f"variable {v.name!r} has the range [{v.low}..{v.high}], "
                                    "wider than 2^62 values (expected a smaller range)", v.pos)
        self.encoding = enc = Encoding([Variable(v.name, v.low, v.high, v.is_bool)
                                        for v in program.variables])
        self.words = enc.words
        # keys inside the generator: 1-d (one word) or rows of words; `tail` is the word axis
        self.tail: tuple[int, ...] = () if enc.words == 1 else (enc.words,)
        vi = program.var_index
        vt = [v.type for v in program.variables]
        vr = program.var_ranges   # compiled code checks only what may overflow in them
        self.var_index, self.var_types, self.var_ranges = vi, vt, vr
        self._literals: dict[tuple, Compiled] = {}
        self.action_names: list[str] = list(program.actions)
        self.cmds: list[_Cmd] = []
        #: per command of the program, its command here (copies share one)
        self.command_of: list[int] = []
        all_atoms: list[list[tuple[int, str, int]]] = []
        for ci, c in enumerate(program.commands):
            if copy_of is not None and copy_of[ci] != ci:
                first = program.commands[copy_of[ci]]
                if not (copy_of[ci] < ci and c.action is not None and first.action is not None
                        and c.module == first.module and c.action != first.action):
                    raise ValueError(f"command {ci} is no copy of command {copy_of[ci]}")
                self.command_of.append(self.command_of[copy_of[ci]])
                continue
            self.command_of.append(len(self.cmds))
            if c.action is None:
                line = c.pos.line if c.pos else ci
                name = f"{program.modules[c.module]}:{line}"
                while name in self.action_names[: len(program.actions)]:
                    name += "'"
                name_id = len(self.action_names)
                self.action_names.append(name)
                action = -1
            else:
                action = program.actions.index(c.action)
                name_id = action
            probs, assigns, clear, uses = [], [], [], set()
            for u in c.updates:
                cp = self._compile(u.prob)
                probs.append(cp)
                uses.update(cp.uses)
                row = []
                for var, e, _ in u.assignments:
                    ce = self._compile(e)
                    uses.update(ce.uses)
                    row.append((var, ce))
                assigns.append(row)
                clear.append(enc.word_masks([var for var, _, _ in u.assignments]))
            small = lambda var: int(enc.high[var] - enc.low[var]) < _GuardTables.MAX_RANGE  # noqa: E731
            atoms, rest = _split_guard(c.guard, vi, small)
            never = isinstance(c.guard, ast.Literal) and c.guard.value is False
            all_atoms.append([] if never else atoms)
            self.cmds.append(_Cmd(len(self.cmds), c.module, action, name_id, probs, assigns,
                                  np.array(clear, dtype=np.int64).reshape((len(c.updates), *self.tail)),
                                  tuple(sorted(uses)), c,
                                  None if rest is None or never else self._compile(rest), never, ci))
        with np.errstate(all="ignore"):
            for cmd in self.cmds:
                self._static(cmd)
        # a command whose guard the tables decide and whose updates are constant: its
        # _Enabled is its allowed states with its constant columns
        self._fixed = [c.all_static and c.residual is None and c.static_error is None
                       for c in self.cmds]
        self._flat0 = self._static_flat()
        self.tables = _GuardTables(enc, all_atoms, [c.never for c in self.cmds])
        self.unlabelled = [c for c in self.cmds if c.action < 0]
        # per action: for each module in its alphabet, that module's commands with the action;
        # and the (module, action) slot of each labelled command (a copied command has one
        # per copy), to skip actions cheaply per batch
        n_act = max(len(program.actions), 1)
        self.n_slots = len(program.modules) * n_act
        action_index = {a: ai for ai, a in enumerate(program.actions)}
        members: dict[tuple[int, int], list[int]] = {}
        slot_cmd, slot = [], []
        for ci, c in enumerate(program.commands):
            if c.action is not None:
                ai = action_index[c.action]
                members.setdefault((ai, c.module), []).append(self.command_of[ci])
                slot_cmd.append(self.command_of[ci])
                slot.append(c.module * n_act + ai)
        self.slot_cmd = np.array(slot_cmd, dtype=np.int64)
        self.slot = np.array(slot, dtype=np.int64)
        self.sync: list[tuple[int, list[np.ndarray]]] = []   # command indices per module
        for ai, a in enumerate(program.actions):
            self.sync.append((ai, [np.array(members.get((ai, mi), []), dtype=np.int64)
                                   for mi, alpha in enumerate(program.alphabets) if a in alpha]))
        self.action_slots = [np.array([mi * n_act + ai for mi, alpha in enumerate(program.alphabets)
                                       if a in alpha], dtype=np.int64)
                             for ai, a in enumerate(program.actions)]
        # the same as rows, padded with the slot n_slots (whose count is 1)
        width = max([len(x) for x in self.action_slots], default=0)
        self.action_slot_rows = np.full((len(self.action_slots), width), self.n_slots, dtype=np.int64)
        for ai, x in enumerate(self.action_slots):
            self.action_slot_rows[ai, : len(x)] = x
        self.label_names = tuple(program.labels)
        self._label_fns = {name: compile_expr(e, vi, vt, vr) for name, e in program.labels.items()}
        self.reward_exprs = self._compile_rewards() if rewards else []
        self.state_reward_names = tuple(r[0] for r in self.reward_exprs if r[1])
        self.action_reward_names = tuple(r[0] for r in self.reward_exprs if r[2])
        defs = {name: str(val).lower() if isinstance(val, bool) else repr(val)
                for name, val in program.constants.items()}
        defs.update({name: str(e) for name, e in program.formulas.items()})
        self.definitions = defs
        self._lenient = False
        self._bad: np.ndarray | None = None
        self._flat: _Flat | None = None
        self._parts: dict[tuple[int, ...], tuple] = {}     # see _part

    def _compile(self, e: ast.Expr) -> Compiled:
        """:func:`compile_expr` over the program's variables; a literal (most probabilities
        once constants are folded) is made without generating code, once per value."""
        if isinstance(e, ast.Literal):
            key = (e.type, e.value)
            c = self._literals.get(key)
            if c is None:
                value = e.value
                c = self._literals[key] = Compiled(lambda v, value=value: value, e.type, (),
                                                   repr(value), True)
            return c
        return compile_expr(e, self.var_index, self.var_types, self.var_ranges)

    # ------------------------------------------------------------- errors
    def error(self, message: str) -> PrismError:
        return PrismError(message, source=self.p.source)

    def _fail(self, cmd: _Cmd | None, message: str, pos: ast.Pos | None,
              key: np.ndarray | None) -> PrismError:
        what = f"{cmd.source.describe(self.p)}: " if cmd is not None else ""
        where = f" in state ({self.encoding.describe(key)})" if key is not None else ""
        return self.p.error(what + message + where, pos if pos is not None else
                            (cmd.source.pos if cmd is not None else None))

    def _mark(self, states: np.ndarray) -> None:
        """Lenient expansion: the batch states *states* break the semantics."""
        self._bad[states] = True

    def _eval(self, f: Compiled, v, n: int, cmd: _Cmd, keys: np.ndarray,
              where: np.ndarray) -> np.ndarray:
        """``f`` over a batch of *n* states (``where``: their batch indices), as an array."""
        try:
            out = f(v)
        except EvalError as exc:
            if exc.index is not None and len(where):
                if self._lenient:
                    raise LenientFailure(int(where[exc.index])) from None
                raise self._fail(cmd, exc.message, exc.pos, keys[where[exc.index]]) from None
            if self._lenient:
                raise LenientFailure(int(where[0])) from None
            raise self._fail(cmd, exc.message, exc.pos, None) from None
        if not isinstance(out, np.ndarray) or out.ndim == 0:
            return np.full(n, out)
        return out

    # ----------------------------------------------------------- per command
    def _static(self, cmd: _Cmd) -> None:
        """Precompute what does not depend on the state: constant probabilities and values.

        A constant that breaks the semantics (probabilities not summing to 1, a value out
        of range) is reported when the command is first enabled in a reachable state.
        """
        enc = self.encoding
        r = len(cmd.probs)
        cmd.const_prob = np.array([f.fn(()) if f.constant else np.nan for f in cmd.probs])
        cmd.prob_dynamic = [j for j, f in enumerate(cmd.probs) if not f.constant]
        cmd.const_set = np.zeros((r, *self.tail), dtype=np.int64)
        cmd.dyn_assigns = []
        cmd.fields = {}             # variable -> (low, high - low) of the dynamic assignments
        cmd.static_error = None
        for j, row in enumerate(cmd.assigns):
            dyn = []
            for k, (var, f) in enumerate(row):
                if f.constant:
                    val = int(f.fn(()))
                    lo, hi = int(enc.low[var]), int(enc.high[var])
                    if not lo <= val <= hi and cmd.static_error is None:
                        cmd.static_error = (f"the update sets {self.p.variables[var].name!r} to {val}, "
                                            f"outside its range [{lo}..{hi}]",
                                            cmd.source.updates[j].assignments[k][2])
                    if lo <= val <= hi:
                        at = (j, enc.word[var]) if self.tail else j
                        cmd.const_set[at] |= (val - lo) << int(enc.shift[var])
                else:
                    dyn.append((k, var, f))
                    lo = int(enc.low[var])
                    cmd.fields[var] = (lo, np.uint64(int(enc.high[var]) - lo))
            cmd.dyn_assigns.append(dyn)
        cmd.all_static = not cmd.prob_dynamic and not any(cmd.dyn_assigns)
        if not cmd.prob_dynamic:
            p = cmd.const_prob
            msg = self._prob_problem(p[:, None])
            if msg is not None and cmd.static_error is None:
                cmd.static_error = (msg[0], cmd.source.updates[msg[1]].pos if msg[1] is not None
                                    else cmd.source.pos)
        cmd.prob_col = cmd.const_prob[:, None]
        cmd.set_col = cmd.const_set[:, None]

    @staticmethod
    def _prob_problem(prob: np.ndarray) -> tuple[str, int | None, int] | None:
        """(message, update, state index) of the first problem of *prob* (updates x states), or None."""
        bad = ~np.isfinite(prob) | (prob < 0)
        if bad.any():
            j, i = np.argwhere(bad)[0]
            return (f"probability {float(prob[j, i])!r} of update {j + 1} (expected a finite "
                    "number >= 0)", int(j), int(i))
        total = prob.sum(axis=0)
        off = np.abs(total - 1.0) > ROW_SUM_TOLERANCE
        if off.any():
            i = int(np.flatnonzero(off)[0])
            if total[i] == 0:
                return "every update has probability 0 (expected probabilities summing to 1)", None, i
            return (f"the probabilities sum to {float(total[i]):.12g} (expected 1 within "
                    f"{ROW_SUM_TOLERANCE:g})"), None, i
        return None

    @staticmethod
    def _prob_bad(prob: np.ndarray) -> np.ndarray:
        """The states (columns) of *prob* (updates x states) whose probabilities break the rules."""
        with np.errstate(invalid="ignore"):
            bad = (~np.isfinite(prob) | (prob < 0)).any(axis=0)
            return bad | (np.abs(prob.sum(axis=0) - 1.0) > ROW_SUM_TOLERANCE)

    def _enable(self, cmd: _Cmd, v, keys: np.ndarray, allowed: np.ndarray) -> _Enabled | None:
        """*cmd* on the states *allowed* by its guard's atoms (batch indices, sorted)."""
        n_all = len(keys)
        states = allowed
        if cmd.residual is not None:   # the rest of the guard, on those states only
            sub = v if len(states) == n_all else _gather(v, cmd.residual.uses, states)
            g = self._eval(cmd.residual, sub, len(states), cmd, keys, states)
            states = states[g]
        n = len(states)
        if n == 0:
            return None
        if cmd.static_error is not None:
            if self._lenient:
                self._mark(states)
                return None
            msg, pos = cmd.static_error
            raise self._fail(cmd, msg, pos, keys[states[0]])
        r = len(cmd.probs)
        if cmd.all_static:  # (updates, 1): the same for every state
            return _Enabled(states, cmd.prob_col, cmd.set_col)
        sub = v if n == n_all else _gather(v, cmd.uses, states)
        enc = self.encoding
        prob = np.empty((r, n), dtype=np.float64)
        prob[:] = cmd.prob_col
        for j in cmd.prob_dynamic:
            prob[j] = self._eval(cmd.probs[j], sub, n, cmd, keys, states)
        setbits = np.empty((r, n, *self.tail), dtype=np.int64)
        setbits[:] = cmd.set_col
        for j, dyn in enumerate(cmd.dyn_assigns):
            for k, var, f in dyn:
                lo, span = cmd.fields[var]
                # the stored field; out of range iff it is not in 0..span as an unsigned
                # number (the subtraction may wrap around: still out of range then)
                off = self._eval(f, sub, n, cmd, keys, states).astype(np.int64) - lo
                if (off.view(np.uint64) > span).any():
                    val = off + lo
                    hi = lo + int(span)
                    bad = (val < lo) | (val > hi)
                    if not self._lenient:
                        i = int(np.flatnonzero(bad)[0])
                        raise self._fail(cmd, f"the update sets {self.p.variables[var].name!r} to "
                                         f"{int(val[i])}, outside its range [{lo}..{hi}]",
                                         cmd.source.updates[j].assignments[k][2], keys[states[i]])
                    self._mark(states[bad])
                    off = np.where(bad, 0, off)
                at = (j, slice(None), enc.word[var]) if self.tail else j
                setbits[at] |= off << enc.shift[var]
        if cmd.prob_dynamic:
            if self._lenient:
                bad = self._prob_bad(prob)
                if bad.any():
                    self._mark(states[bad])
            else:
                problem = self._prob_problem(prob)
                if problem is not None:
                    msg, j, i = problem
                    pos = cmd.source.updates[j].pos if j is not None else cmd.source.pos
                    raise self._fail(cmd, msg, pos, keys[states[i]])
        return _Enabled(states, prob, setbits)

    # ------------------------------------------------------------- expand
    def expand(self, batch: Batch, *, lenient: bool = False) -> Expansion:
        """The choices of the states of *batch*: one block per unlabelled command and per action."""
        keys, v = batch.keys, batch.columns
        self._lenient = lenient
        self._bad = np.zeros(len(batch), dtype=bool) if lenient else None
        try:
            blocks = self._blocks(batch, keys, v)
        finally:
            self._lenient = False
        bad, self._bad = self._bad, None
        if bad is None or not bad.any():
            return Expansion(blocks, None if bad is None else bad)
        kept = []
        for b in blocks:    # drop the choices of states that break the semantics
            keep = ~bad[b.state]
            if keep.all():
                kept.append(b)
            elif keep.any():
                kept.append(b.take(keep))
        return Expansion(kept, bad)

    def _block(self, state: np.ndarray, action, K: np.ndarray, P: np.ndarray) -> ChoiceBlock:
        """A padded block from the generator's keys *K* (``(n, w, *tail)``)."""
        return ChoiceBlock.padded(state, action, K if self.tail else K[..., None], P)

    def _blocks(self, batch: Batch, keys: np.ndarray, v) -> list[ChoiceBlock]:
        if not self.tail:
            keys = keys[:, 0]
        enabled: dict[int, _Enabled] = {}
        self._flat = None
        self._parts = {}
        cmds = self.cmds
        with np.errstate(all="ignore"):
            fixed = self._fixed
            for ci, allowed in self.tables.enabled(batch):
                if fixed[ci]:
                    cmd = cmds[ci]
                    enabled[ci] = _Enabled(allowed, cmd.prob_col, cmd.set_col)
                    continue
                en = self._enable(cmds[ci], v, keys, allowed)
                if en is not None:
                    enabled[ci] = en
        blocks = []
        for cmd in self.unlabelled:
            en = enabled.get(cmd.index)
            if en is None:
                continue
            n, r = len(en.states), len(cmd.probs)
            t_key = (keys[en.states][:, None] & ~cmd.clear[None]) | np.swapaxes(en.setbits, 0, 1)
            blocks.append(self._block(en.states, cmd.name_id, t_key, np.broadcast_to(en.prob.T, (n, r))))
        if self.sync and enabled:
            on = np.fromiter(enabled, dtype=np.int64, count=len(enabled))
            is_on = np.zeros(len(self.cmds), dtype=bool)
            is_on[on] = True
            live = is_on[self.slot_cmd]
            slots = self.slot[live]
            count = np.bincount(slots, minlength=self.n_slots + 1)
            count[self.n_slots] = 1                     # (the padding of action_slot_rows)
            owner = np.zeros(self.n_slots, dtype=np.int64)
            owner[slots] = self.slot_cmd[live]          # the command of a slot with one
            c = count[self.action_slot_rows]
            # the actions where every module has an enabled command (and those with one each)
            ready = np.flatnonzero(c.min(axis=1) > 0).tolist()
            single = (c.max(axis=1) == 1).tolist()
            for ai in ready:
                if single[ai]:
                    cmds = [self.cmds[i] for i in owner[self.action_slots[ai]].tolist()]
                    block = self._synchronise_single(ai, cmds, enabled, keys)
                else:
                    block = self._synchronise(ai, [idx[is_on[idx]].tolist() for idx in self.sync[ai][1]],
                                              enabled, keys)
                if block is not None:
                    blocks.append(block)
        return blocks

    def _part(self, idx: list[int], enabled: dict[int, _Enabled], n_states: int):
        """The enabled commands *idx* of one module with one action, merged by state: their
        states (sorted), command and place in its states per entry, entries per state and
        the first entry of each state, whether no state has two, whether every command has
        one update (made once per batch: an action's module often has the same commands in
        several actions)."""
        key = tuple(idx)
        got = self._parts.get(key)
        if got is not None:
            return got
        if len(idx) == 1:
            st = enabled[idx[0]].states
            st, ci, po = st, np.full(len(st), idx[0]), np.arange(len(st))
            one = True
        else:
            sts = [enabled[c].states for c in idx]
            sizes = [len(x) for x in sts]
            st = np.concatenate(sts)
            ci = np.repeat(np.array(idx, dtype=np.int64), sizes)
            po = np.arange(len(st)) - np.repeat(np.cumsum(sizes) - sizes, sizes)
            order = np.argsort(st, kind="stable")
            st, ci, po = st[order], ci[order], po[order]
            one = None
        count = np.bincount(st, minlength=n_states)
        if one is None:
            one = int(count.max()) <= 1
        got = (st, ci, po, count, np.cumsum(count) - count, one,
               all(len(self.cmds[c].probs) == 1 for c in idx))
        self._parts[key] = got
        return got

    def _synchronise(self, ai: int, on: list[list[int]], enabled: dict[int, _Enabled],
                     keys: np.ndarray) -> ChoiceBlock | None:
        """The choices of action *ai*: every combination of the modules' enabled commands
        (*on*: each module's enabled commands with the action), with their transitions (the
        product of the commands' updates)."""
        n_states = len(keys)
        parts = [self._part(here, enabled, n_states) for here in on]
        # the states where every module has an enabled command, and each combination of
        # the modules' commands there (their command and place in its states)
        if len(parts) == 1:
            src, cols = parts[0][0], [(parts[0][1], parts[0][2])]
        else:
            ok = parts[0][3] > 0
            for p_ in parts[1:]:
                ok &= p_[3] > 0
            if not ok.any():
                return None
            s0, c0, p0 = parts[0][:3]
            keep = ok[s0]
            src = s0[keep]
            cols = [(c0[keep], p0[keep])]
            for _, c, p_, cnt, starts, one, _ in parts[1:]:
                if one:                       # one command a state: no branching
                    pick = starts[src]
                else:
                    reps = cnt[src]
                    pick = concat_ranges(starts[src], reps)
                    src = np.repeat(src, reps)
                    cols = [(np.repeat(cc, reps), np.repeat(pp, reps)) for cc, pp in cols]
                cols.append((c[pick], p_[pick]))
        n = len(src)
        # transitions: each module's command branches over its updates; the updates of all
        # enabled commands come from flat tables, so there is no loop over commands here
        ft = self._flat_tables(enabled)
        t_choice = None                       # (None: one transition a choice so far)
        t_key = keys[src]
        t_prob = np.ones(n)
        for (cmd_idx, pos), part in zip(cols, parts):
            c = cmd_idx if t_choice is None else cmd_idx[t_choice]
            p_ = pos if t_choice is None else pos[t_choice]
            if part[6]:                       # one update each: no branching
                t_key = (t_key & ~ft.C[ft.cbase[c]]) | ft.S[ft.sbase[c] + p_ * ft.spos[c]]
                t_prob = t_prob * ft.P[ft.pbase[c] + p_ * ft.ppos[c]]
                continue
            r = ft.nup[c]
            first = np.cumsum(r) - r
            j = np.arange(int(r.sum())) - np.repeat(first, r)
            c = np.repeat(c, r)
            p_ = np.repeat(p_, r)
            t_choice = np.repeat(np.arange(n) if t_choice is None else t_choice, r)
            fp = ft.pbase[c] + j * ft.pstride[c] + p_ * ft.ppos[c]
            fs = ft.sbase[c] + j * ft.sstride[c] + p_ * ft.spos[c]
            t_key = (np.repeat(t_key, r, axis=0) & ~ft.C[ft.cbase[c] + j]) | ft.S[fs]
            t_prob = np.repeat(t_prob, r) * ft.P[fp]
        # the transitions are grouped by choice (t_choice does not decrease)
        count = np.ones(n, dtype=np.int64) if t_choice is None else np.bincount(t_choice, minlength=n)
        return ChoiceBlock(src, np.full(n, ai, dtype=np.int32), count,
                           t_key if self.tail else t_key[:, None], t_prob)

    def _static_flat(self) -> _Flat:
        """:meth:`_flat_tables` of the commands' constant columns (``_static``)."""
        tail = self.tail
        r = np.array([len(c.probs) for c in self.cmds], dtype=np.int64)
        base = np.cumsum(r) - r
        ones, zeros = np.ones(len(r), dtype=np.int64), np.zeros(len(r), dtype=np.int64)

        def cat(parts, shape):
            return np.concatenate(parts) if parts else np.zeros(shape, dtype=np.int64)

        return _Flat(r, base, ones, zeros, base, ones, zeros, base,
                     P=cat([c.prob_col.ravel() for c in self.cmds], (0,)).astype(np.float64),
                     S=cat([c.set_col.reshape((-1, *tail)) for c in self.cmds], (0, *tail)),
                     C=cat([c.clear for c in self.cmds], (0, *tail)))

    def _flat_tables(self, enabled: dict[int, _Enabled]) -> _Flat:
        """The updates of every enabled command in flat arrays (made once per batch).

        Update ``j`` of command ``c`` at its enabled state number ``p`` has probability
        ``P[pbase[c] + j * pstride[c] + p * ppos[c]]`` (a command whose probabilities do not
        depend on the state stores one column: ``ppos = 0``), new fields ``S[...]`` (a row
        of words) likewise, and clears the fields ``C[cbase[c] + j]``. The constant
        columns of every command come first (:meth:`_static_flat`), then the values of the
        enabled commands whose updates depend on the state.
        """
        if self._flat is not None:
            return self._flat
        f0 = self._flat0
        dyn = [c for c in enabled if not self.cmds[c].all_static and self.cmds[c].action >= 0]
        if not dyn:
            self._flat = f0
            return f0
        tail = self.tail
        ft = _Flat(f0.nup, f0.pbase.copy(), f0.pstride.copy(), f0.ppos.copy(), f0.sbase.copy(),
                   f0.sstride.copy(), f0.spos.copy(), f0.cbase, P=None, S=None, C=f0.C)
        ps, ss = [f0.P], [f0.S]
        po, so = len(f0.P), len(f0.S)
        for c in dyn:
            en = enabled[c]
            ft.pbase[c], ft.pstride[c], ft.ppos[c] = po, en.prob.shape[1], int(en.prob.shape[1] > 1)
            ft.sbase[c], ft.sstride[c], ft.spos[c] = so, en.setbits.shape[1], int(en.setbits.shape[1] > 1)
            ps.append(en.prob.ravel())
            ss.append(en.setbits.reshape((-1, *tail)))
            po, so = po + en.prob.size, so + en.setbits.shape[0] * en.setbits.shape[1]
        ft.P = np.concatenate(ps)
        ft.S = np.concatenate(ss)
        self._flat = ft
        return ft

    def _synchronise_single(self, ai: int, cmds: list[_Cmd], enabled: dict[int, _Enabled],
                            keys: np.ndarray) -> ChoiceBlock | None:
        """:meth:`_synchronise` when each module has one enabled command with the action: one
        choice per state where all are enabled, its entries the product of the updates."""
        ens = [enabled[c.index] for c in cmds]
        src = ens[0].states
        for en in ens[1:]:
            src = np.intersect1d(src, en.states, assume_unique=True)
            if not len(src):
                return None
        n = len(src)
        K = keys[src][:, None]
        P = np.ones((n, 1))
        for cmd, en in zip(cmds, ens):
            pos = np.searchsorted(en.states, src)
            sb = en.setbits if en.setbits.shape[1] == 1 else en.setbits[:, pos]   # (r, n or 1, *tail)
            pr = en.prob if en.prob.shape[1] == 1 else en.prob[:, pos]
            K = ((K[:, :, None] & ~cmd.clear[None, None])
                 | np.swapaxes(sb, 0, 1)[:, None]).reshape((n, -1, *self.tail))
            P = (P[:, :, None] * pr.T[:, None, :]).reshape(n, -1)
        return self._block(src, ai, K, P)

    # ----------------------------------------------------- labels and rewards
    def _compile_rewards(self):
        out = []
        vi, vt, vr = self.var_index, self.var_types, self.var_ranges
        for rm in self.p.rewards:
            state = [(compile_expr(g, vi, vt, vr), compile_expr(val, vi, vt, vr))
                     for g, val, _ in rm.state_items]
            action = [(a, compile_expr(g, vi, vt, vr), compile_expr(val, vi, vt, vr))
                      for a, g, val, _ in rm.action_items]
            out.append((rm.name, state, action))
        return out

    def labels(self, batch: Batch) -> dict[str, np.ndarray]:
        v, F = batch.columns, len(batch)
        out = {}
        with np.errstate(all="ignore"):
            for name, f in self._label_fns.items():
                try:
                    out[name] = np.broadcast_to(np.asarray(f(v), dtype=bool), (F,))
                except EvalError as exc:
                    k = batch.keys[exc.index] if exc.index is not None else None
                    raise self._fail(None, f'label "{name}": {exc.message}', exc.pos, k) from None
        return out

    def state_rewards(self, batch: Batch) -> dict[str, np.ndarray]:
        v, F = batch.columns, len(batch)
        out = {}
        with np.errstate(all="ignore"):
            for rname, sitems, _ in self.reward_exprs:
                if not sitems:
                    continue
                total = np.zeros(F)
                for g, val in sitems:
                    try:
                        gv = np.broadcast_to(np.asarray(g(v), dtype=bool), (F,))
                        total += np.where(gv, np.broadcast_to(val(v), (F,)), 0.0)
                    except EvalError as exc:
                        k = batch.keys[exc.index] if exc.index is not None else None
                        raise self._fail(None, f"rewards {rname!r}: {exc.message}", exc.pos, k) from None
                out[rname] = total
        return out

    def action_rewards(self, batch: Batch, state: np.ndarray, action: np.ndarray) -> dict[str, np.ndarray]:
        """Action rewards of each choice (by its action) at its state."""
        n = len(state)
        cols = batch.columns
        v = [None] * len(cols)
        uses = {i for _, _, items in self.reward_exprs for _, g, val in items for i in (*g.uses, *val.uses)}
        for i in uses:
            v[i] = cols[i][state]
        n_actions = len(self.p.actions)
        out = {}
        with np.errstate(all="ignore"):
            for rname, _, items in self.reward_exprs:
                if not items:
                    continue
                total = np.zeros(n)
                for act, g, val in items:
                    match = self._matches(act, action, n_actions)
                    if not match.any():
                        continue
                    try:
                        gv = np.broadcast_to(np.asarray(g(v), dtype=bool), (n,))
                        hit = match & gv
                        if hit.any():
                            total += np.where(hit, np.broadcast_to(val(v), (n,)), 0.0)
                    except EvalError as exc:
                        k = batch.keys[state[exc.index]] if exc.index is not None else None
                        raise self._fail(None, f"rewards {rname!r}: {exc.message}", exc.pos, k) from None
                out[rname] = total
        return out

    def _matches(self, act: str | None, action: np.ndarray, n_actions: int) -> np.ndarray:
        """The choices (by action id) an action reward item of action *act* applies to
        (None: every unlabelled command's)."""
        return action >= n_actions if act is None else action == self.p.actions.index(act)

    # ------------------------------------------------------- initial states
    def initial_states(self, limit: int) -> np.ndarray:
        p, enc = self.p, self.encoding
        if p.init is None:
            return enc.encode([np.array([v.init]) for v in p.variables], 1)
        cols = initial_valuations(p, limit)
        return enc.encode(cols, len(cols[0]) if cols else 1)


# ------------------------------------------------------------ init...endinit
class _Domain:
    """The values a variable may still take: an interval ``lo..hi`` or a sorted array."""

    def __init__(self, lo: int, hi: int) -> None:
        self.lo, self.hi = lo, hi
        self.values: np.ndarray | None = None

    @property
    def size(self) -> int:
        return len(self.values) if self.values is not None else max(self.hi - self.lo + 1, 0)

    def array(self) -> np.ndarray:
        if self.values is not None:
            return self.values
        return np.arange(self.lo, self.hi + 1, dtype=np.int64)

    def restrict(self, keep: np.ndarray) -> None:
        """Keep the values of :meth:`array` where *keep* holds."""
        self.values = self.array()[keep]

    def bound(self, op: str, k) -> bool:
        """Narrow the interval by ``x op k``; False if it is no interval bound."""
        if self.values is not None:
            return False
        import math

        if op in ("<", "<="):
            kk = math.floor(k) if op == "<=" else math.ceil(k) - 1
            self.hi = min(self.hi, int(kk))
        elif op in (">", ">="):
            kk = math.ceil(k) if op == ">=" else math.floor(k) + 1
            self.lo = max(self.lo, int(kk))
        elif op == "=":
            if k != int(k):
                self.lo, self.hi = 1, 0
            else:
                self.lo, self.hi = max(self.lo, int(k)), min(self.hi, int(k))
        else:
            return False
        return True

    def contains(self, x: np.ndarray) -> np.ndarray:
        if self.values is not None:
            return np.isin(x, self.values)
        return (x >= self.lo) & (x <= self.hi)


def initial_valuations(program: Program, limit: int) -> list[np.ndarray]:
    """The solutions of the program's ``init...endinit`` expression, one column per
    variable (Booleans as 0/1), in lexicographic order of the valuations.

    The expression's top-level conjuncts over one variable narrow its values (an
    interval for a comparison with a constant, else by evaluating the conjunct on the
    values); a conjunct ``x = e`` with ``e`` free of ``x`` computes ``x``; the other
    conjuncts are solved by enumeration, per group of variables they connect. A group
    whose enumeration would try more than :data:`INIT_ENUMERATION_LIMIT` valuations,
    and more solutions than *limit*, are errors naming the file and line.
    """
    p = program
    e = p.init
    vs = p.variables
    vi = p.var_index
    vt = [v.type for v in vs]
    vr = p.var_ranges
    n = len(vs)

    def fail(message: str) -> PrismError:
        return p.error(message, e.pos)

    def fail_at(exc: EvalError, cols: list) -> PrismError:
        """The init expression's evaluation error, with the valuation it met."""
        where = ""
        if exc.index is not None:
            parts = []
            for i, c in enumerate(cols):
                if c is None:
                    continue
                c = np.asarray(c)
                x = c[exc.index] if c.ndim else c
                parts.append(f"{vs[i].name}={str(bool(x)).lower() if vs[i].is_bool else int(x)}")
            where = f" in state ({', '.join(parts)})" if parts else ""
        return p.error(f"the init...endinit expression: {exc.message}{where}", exc.pos)

    def evaluate(f: Compiled, cols: list, size: int) -> np.ndarray:
        with np.errstate(all="ignore"):
            try:
                out = f(cols)
            except EvalError as exc:
                raise fail_at(exc, cols) from None
        return np.broadcast_to(np.asarray(out, dtype=bool), (size,))

    def var_cols(i: int, values: np.ndarray) -> np.ndarray:
        return values.astype(bool) if vs[i].is_bool else values

    dom = [_Domain(v.low, v.high) for v in vs]
    rest: list[tuple[ast.Expr, tuple[int, ...]]] = []
    none = fail("no valuation satisfies the init...endinit expression (expected at least one "
                "initial state)")
    for c in _conjuncts(e):
        if isinstance(c, ast.Literal):
            if c.value is False:
                raise none
            continue
        used = tuple(sorted({vi[x.name] for x in ast.identifiers(c)}))
        if len(used) == 1:
            i = used[0]
            atom = _atom(c, vi)
            if atom is not None and dom[i].bound(atom[1], atom[2]):
                continue
            if dom[i].size <= _DOMAIN_LIMIT:
                vals = dom[i].array()
                cols: list = [None] * n
                cols[i] = var_cols(i, vals)
                dom[i].restrict(evaluate(compile_expr(c, vi, vt, vr), cols, len(vals)))
                continue
        rest.append((c, used))
    if any(d.size == 0 for d in dom):
        raise none
    # equalities x = e that compute x from other variables (no cycles)
    defined: dict[int, tuple[Compiled, tuple[int, ...]]] = {}
    constraints: list[tuple[ast.Expr, tuple[int, ...]]] = []

    def depends(i: int, on: int, seen: set[int]) -> bool:
        if i == on:
            return True
        if i in seen or i not in defined:
            return False
        seen.add(i)
        return any(depends(j, on, seen) for j in defined[i][1])

    for c, used in rest:
        target = None
        if isinstance(c, ast.Binary) and c.op in ("=", "<=>"):
            for lhs, rhs in ((c.left, c.right), (c.right, c.left)):
                if isinstance(lhs, ast.Ident) and lhs.name in vi:
                    x = vi[lhs.name]
                    others = tuple(sorted({vi[y.name] for y in ast.identifiers(rhs)}))
                    if x not in others and x not in defined and not any(
                            depends(j, x, set()) for j in others):
                        target = (x, rhs, others)
                        break
        if target is not None:
            x, rhs, others = target
            defined[x] = (compile_expr(rhs, vi, vt, vr), others)
        else:
            constraints.append((c, used))
    # groups of variables connected by constraints or definitions
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for _, used in constraints:
        for j in used[1:]:
            parent[find(j)] = find(used[0])
    for x, (_, others) in defined.items():
        for j in others:
            parent[find(j)] = find(x)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    solutions: list[tuple[list[int], list[np.ndarray]]] = []
    for members in groups.values():
        mine = set(members)
        free = [i for i in members if i not in defined]
        cons = [compile_expr(c, vi, vt, vr) for c, used in constraints if used and used[0] in mine]
        order = []                          # definitions, each after those it reads
        pending = [x for x in members if x in defined]
        done = set(free)
        while pending:
            ready = [x for x in pending if all(j in done for j in defined[x][1])]
            order += ready
            done.update(ready)
            pending = [x for x in pending if x not in ready]
        if not cons and not order:
            solutions.append((members, [dom[i].array() for i in members]))   # independent
            continue
        space = 1
        for i in free:
            space *= dom[i].size
        if space > INIT_ENUMERATION_LIMIT:
            names = ", ".join(vs[i].name for i in free)
            raise fail(f"init...endinit: cannot enumerate the initial states: the constraint on "
                       f"{names} leaves {space:,} valuations to try, more than the "
                       f"{INIT_ENUMERATION_LIMIT:,} enumerated (bound or fix these variables by "
                       "conjuncts over one variable, e.g. x<=3 or x=0, or equalities x=y)")
        arrays = [dom[i].array() for i in free]
        sizes = [len(a) for a in arrays]
        found: list[list[np.ndarray]] = []
        for start in range(0, space, _STEP):
            idx = np.arange(start, min(space, start + _STEP), dtype=np.int64)
            cols = [None] * n
            raw: dict[int, np.ndarray] = {}
            rem = idx
            for i, a, s in zip(free[::-1], arrays[::-1], sizes[::-1]):   # first varies slowest
                raw[i] = a[rem % s]
                rem = rem // s
            for i in free:
                cols[i] = var_cols(i, raw[i])
            ok = np.ones(len(idx), dtype=bool)
            for x in order:
                f, _ = defined[x]
                with np.errstate(all="ignore"):
                    try:
                        val = np.broadcast_to(np.asarray(f(cols)), (len(idx),))
                    except EvalError as exc:
                        raise fail_at(exc, cols) from None
                if vs[x].is_bool:
                    val = val.astype(bool)
                    raw[x] = val.astype(np.int64)
                else:
                    valid = val == np.round(val) if val.dtype.kind == "f" else np.ones(len(idx), bool)
                    raw[x] = np.where(valid, val, dom[x].lo - 1).astype(np.int64)
                ok &= dom[x].contains(raw[x])
                cols[x] = var_cols(x, raw[x])
            for f in cons:
                ok &= evaluate(f, cols, len(idx))
            if ok.any():
                found.append([raw[i][ok] for i in members])
        if not found:
            raise none
        solutions.append((members, [np.concatenate([f[k] for f in found]) for k in range(len(members))]))
    total = 1
    for _, cols in solutions:
        total *= len(cols[0])
    if total == 0:
        raise none
    if total > limit:
        raise StateLimitError(f"the model has more than {limit:,} reachable states, the state "
                              f"limit (init...endinit alone has {total:,} solutions; raise it with "
                              "--state-limit N, or limit= of ltlmdp.prism.build)", source=p.source)
    out: list[np.ndarray | None] = [None] * n
    reps = total
    tile = 1
    for members, cols in solutions:        # the product of the groups' solutions
        k = len(cols[0])
        reps //= k
        for i, c in zip(members, cols):
            out[i] = np.tile(np.repeat(c.astype(np.int64), reps), tile)
        tile *= k
    order = np.lexsort(out[::-1]) if n else np.zeros(total, dtype=np.int64)
    return [c[order] for c in out]
