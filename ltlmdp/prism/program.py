"""A checked PRISM program: what the semantic passes (:mod:`ltlmdp.prism.passes`) make of a
parsed model file, and all the builder (:mod:`ltlmdp.prism.builder`) reads.

- :class:`Program` -- model kind, variables, modules, commands, labels, rewards, constants
- :class:`Var` -- a state variable with its range and initial value
- :class:`CheckedCommand`, :class:`CheckedUpdate` -- commands with expressions substituted,
  type-checked and folded
- :class:`RewardModel` -- a reward structure's state and action items

The result knows nothing of the syntax tree's file layout.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from ltlmdp.errors import PrismError
from ltlmdp.prism import ast
from ltlmdp.prism.parser import error_at

__all__ = ["Program", "Var", "CheckedCommand", "CheckedUpdate", "RewardModel", "describe_command"]


@dataclass(frozen=True)
class Var:
    """A state variable: ``low..high`` (``0..1`` for a Boolean), its initial value."""

    name: str
    index: int
    low: int
    high: int
    init: int | None
    is_bool: bool
    module: str | None
    pos: ast.Pos | None

    @property
    def type(self) -> str:
        return "bool" if self.is_bool else "int"


@dataclass(frozen=True)
class CheckedUpdate:
    """One probabilistic branch: probability and ``(variable index, value, position)``s."""

    prob: ast.Expr
    assignments: tuple[tuple[int, ast.Expr, ast.Pos | None], ...]
    pos: ast.Pos | None


def describe_command(action: str | None, module: str, base: str) -> str:
    """``command [a] of module M`` (``(renamed from B)`` for a renamed module's copy)."""
    act = f"[{action}]" if action else "[]"
    return f"command {act} of module {module}" + (f" (renamed from {base})" if base != module else "")


@dataclass(frozen=True)
class CheckedCommand:
    """A command of module ``modules[module]`` (``action`` None for ``[]``)."""

    module: int
    action: str | None
    guard: ast.Expr
    updates: tuple[CheckedUpdate, ...]
    pos: ast.Pos | None

    def describe(self, program: "Program") -> str:
        return describe_command(self.action, program.modules[self.module],
                                program.module_bases[self.module])


@dataclass(frozen=True)
class RewardModel:
    """A reward structure: state items ``(guard, value)`` and action items ``(action, guard, value)``."""

    name: str
    state_items: tuple[tuple[ast.Expr, ast.Expr, ast.Pos | None], ...]
    action_items: tuple[tuple[str | None, ast.Expr, ast.Expr, ast.Pos | None], ...]


@dataclass(frozen=True)
class Program:
    """A checked PRISM program, ready for the builder.

    Expressions refer to variables by name; constants are substituted and folded.
    """

    source: str
    kind: str
    variables: tuple[Var, ...]
    modules: tuple[str, ...]
    module_bases: tuple[str, ...]
    commands: tuple[CheckedCommand, ...]
    actions: tuple[str, ...]
    alphabets: tuple[frozenset[str], ...]
    labels: Mapping[str, ast.Expr]
    rewards: tuple[RewardModel, ...]
    init: ast.Expr | None
    constants: Mapping[str, int | float | bool]
    formulas: Mapping[str, ast.Expr]
    text: str = field(default="", repr=False)

    @property
    def var_index(self) -> dict[str, int]:
        return {v.name: v.index for v in self.variables}

    @property
    def var_types(self) -> dict[str, str]:
        return {v.name: v.type for v in self.variables}

    @property
    def var_ranges(self) -> list[tuple[int, int]]:
        """``(low, high)`` of each variable, by index (what compiled code may assume)."""
        return [(v.low, v.high) for v in self.variables]

    def error(self, message: str, pos: ast.Pos | None, detail: str | None = None) -> PrismError:
        """A :class:`PrismError` at *pos* of this program's file."""
        return error_at(message, pos, self.source, self.text, detail)

    def expression(self, text: str, *, source: str = "<expression>", want: str | None = "bool"
                   ) -> ast.Expr:
        """Parse *text* as an expression over this program's variables, formulas and constants.

        Returns the expression expanded, substituted, type-checked (of type *want*
        unless None) and folded. Labels are not expanded (a quoted name is an error).
        """
        from ltlmdp.prism.passes.constants import expression_over  # (the passes import this module)

        return expression_over(text, self.formulas, self.constants, self.var_types,
                               source=source, want=want)
