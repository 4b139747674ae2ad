"""Random PRISM programs for cross-checks against Storm.

A program has 2-4 modules over small ranges and Booleans, a global variable,
constants (some left undefined and given as values), formulas, a module made
by renaming another one (the renaming swaps two variables of the copy), actions
shared by several modules, probabilistic updates with exact fractions, labels,
and sometimes an ``init ... endinit`` block, a DTMC type or a missing type
keyword. Every assignment stays in range (``min``/``max``/``mod``), no
synchronising command writes the global, and ``mod`` only sees values >= 0
(Storm 2.0 computes ``mod(-6, 3)`` as 3).

With ``rewards=True`` the program also has three reward structures, ``"mixed"`` (state
and action rewards), ``"act"`` (action rewards of labelled and unlabelled commands) and
``"st"`` (state rewards), with non-negative values (fractions, and expressions over the
variables), and a command ``[] true -> true`` that leaves no state without one: Storm
gives the self-loop it adds to a deadlock state no reward, PRISM and ltlmdp the state's
(the structures come in this order: see ``tests/test_prism_reward_structures.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

PROBS = [("1/2", "1/2"), ("1/3", "2/3"), ("1/4", "3/4"), ("2/5", "3/5"), ("p", "1-p")]


@dataclass
class Generated:
    text: str
    storm_text: str
    constants: dict[str, str]
    labels: list[str]
    dtmc: bool
    init_block: bool
    notes: list[str] = field(default_factory=list)
    rewards: list[str] = field(default_factory=list)


def _cmp(rng, var: str, hi: int) -> str:
    op = rng.choice(["=", "!=", "<", "<=", ">", ">="])
    return f"{var} {op} {int(rng.integers(0, hi + 1))}"


def _guard(rng, ints: list[tuple[str, int]], bools: list[str]) -> str:
    parts = []
    for _ in range(int(rng.integers(1, 3))):
        if bools and rng.random() < 0.3:
            b = str(rng.choice(bools))
            parts.append(b if rng.random() < 0.5 else f"!{b}")
        else:
            v, hi = ints[int(rng.integers(len(ints)))]
            parts.append(_cmp(rng, v, hi))
    if len(parts) == 2 and rng.random() < 0.3:
        return f"({parts[0]}) | ({parts[1]})"
    return " & ".join(parts)


def _value(rng, var: str, hi: int, readable: list[tuple[str, int]]) -> str:
    other, ohi = readable[int(rng.integers(len(readable)))]
    k = int(rng.integers(1, 3))
    return str(rng.choice([
        f"min({var}+{k}, {hi})", f"max({var}-{k}, 0)", f"mod({var}+{other}, {hi + 1})",
        f"{int(rng.integers(0, hi + 1))}", f"({other} > {ohi // 2} ? {hi} : 0)",
        f"min(floor(({var}+{other})/2), {hi})",
    ]))


REWARD_VALUES = ["1", "2", "1/2", "3/4", "x1 + 1", "(g > 1 ? 3 : 1/3)", "TT", "p"]


def _reward_items(rng, ints, bools, actions: list[str], n_state: int, n_action: int) -> list[str]:
    items = []
    for _ in range(n_state):
        items.append(f"  {_guard(rng, ints, bools)} : {rng.choice(REWARD_VALUES)};")
    for _ in range(n_action):
        act = str(rng.choice(actions))
        guard = "true" if rng.random() < 0.4 else _guard(rng, ints, bools)
        items.append(f"  [{act}] {guard} : {rng.choice(REWARD_VALUES)};")
    return items


def random_program(seed: int, *, rewards: bool = False) -> Generated:
    rng = np.random.default_rng(seed)
    n_mod = int(rng.integers(2, 4))
    dtmc = rng.random() < 0.25
    init_block = rng.random() < 0.2
    lines = []
    header = "dtmc" if dtmc else ("mdp" if rng.random() < 0.5 else "")
    const_lines = ["const double p = 1/3;", "const int H;", "const int TT = H + 1;"]
    rng.shuffle(const_lines)                     # defined in any order
    lines += const_lines
    constants = {"H": str(int(rng.integers(1, 3)))}
    lines.append("global g : [0..3]" + ("" if init_block else " init 1") + ";")
    lines.append("formula busy = x1 > 0 & x2 > 0;")
    actions = ["a", "b", "c"]
    ints_all: list[tuple[str, int]] = [("g", 3)]
    bools_all: list[str] = []
    for m in range(1, n_mod + 1):
        ints_all.append((f"x{m}", 2 if m != 2 else 3))
        bools_all.append(f"f{m}")
    modules = []
    used: set[str] = set()       # the actions of commands (a reward may only name those)
    for m in range(1, n_mod + 1):
        if m == 2 and n_mod >= 2:
            continue   # module 2 is a renamed copy of module 1, made below
        x, hi, f = f"x{m}", (2 if m != 2 else 3), f"f{m}"
        body = [f"  {x} : [0..{hi}]" + ("" if init_block else f" init {int(rng.integers(0, hi + 1))}") + ";",
                f"  {f} : bool" + ("" if init_block else f" init {'true' if rng.random() < 0.5 else 'false'}") + ";"]
        for _ in range(int(rng.integers(2, 5))):
            act = str(rng.choice(actions + ["", ""]))
            if act:
                used.add(act)
                if m == 1 and n_mod >= 2:      # the renamed copy swaps a and b
                    used.add({"a": "b", "b": "a"}.get(act, act))
            guard = _guard(rng, ints_all + [("TT", 3)], bools_all)
            if rng.random() < 0.2:
                guard += " & !busy"
            n_up = int(rng.integers(1, 3))
            ups = []
            for _ in range(n_up):
                assigns = [f"({x}'={_value(rng, x, hi, ints_all)})"]
                if rng.random() < 0.4:
                    assigns.append(f"({f}'={'!' if rng.random() < 0.5 else ''}{f})")
                if not act and rng.random() < 0.3:  # only unlabelled commands write the global
                    assigns.append(f"(g'=mod(g+{x}, 4))")
                ups.append(" & ".join(assigns))
            if n_up == 1:
                rhs = ups[0] if rng.random() < 0.8 else "true"
            else:
                pa, pb = PROBS[int(rng.integers(len(PROBS)))]
                rhs = f"{pa} : {ups[0]} + {pb} : {ups[1]}"
            body.append(f"  [{act}] {guard} -> {rhs};")
        if rewards and m == 1:
            body.append("  [] true -> true;")   # no deadlock (see the module docstring)
        modules.append((m, f"module M{m}\n" + "\n".join(body) + "\nendmodule"))
    lines += [text for _, text in modules]
    if n_mod >= 2:
        # the copy reads x2 where the original reads x1 and the other way round: a swap
        lines.append("module M2 = M1 [x1=x2, x2=x1, f1=f2, f2=f1, a=b, b=a] endmodule")
        lines[lines.index(modules[0][1])] = modules[0][1].replace("[0..2]", "[0..3]", 1) \
            .replace("min(x1+1, 2)", "min(x1+1, 3)").replace("min(x1+2, 2)", "min(x1+2, 3)")
    labels = ["l1", "l2", "l3"]
    lines.append(f'label "l1" = {_guard(rng, ints_all, bools_all)};')
    lines.append(f'label "l2" = {_guard(rng, ints_all, bools_all)};')
    lines.append('label "l3" = busy | g = 3;')
    reward_names = []
    if rewards:
        rrng = np.random.default_rng([seed, 7])    # (the program above as without rewards)
        for name, n_state, n_action in (("mixed", int(rrng.integers(1, 3)), int(rrng.integers(1, 3))),
                                        ("act", 0, int(rrng.integers(1, 4))),
                                        ("st", int(rrng.integers(1, 3)), 0)):
            items = _reward_items(rrng, ints_all, bools_all, sorted(used) + [""], n_state, n_action)
            lines.append(f'rewards "{name}"\n' + "\n".join(items) + "\nendrewards")
            reward_names.append(name)
    if init_block:
        lines.append("init x1 <= 1 & g < 2 endinit")
    # Storm wants the type first and each constant defined before it is used
    ordered = ["const double p = 1/3;", "const int H;", "const int TT = H + 1;"]
    storm_lines = [header or "mdp"] + ordered + [x for x in lines if x not in ordered]
    if header:
        lines.insert(int(rng.integers(0, len(lines) + 1)), header)  # the type may come after declarations
    return Generated("\n".join(lines) + "\n", "\n".join(storm_lines) + "\n", constants, labels, dtmc,
                     init_block, rewards=reward_names)
