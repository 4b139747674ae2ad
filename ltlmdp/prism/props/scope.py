"""The names a property may use: the variables, constants, formulas and labels of the model
and of the property file.

- :class:`Scope` -- those names, from a built model (:meth:`Scope.of_model`) or a checked
  program (:meth:`Scope.of_program`); the file's constants evaluated by the constants
  table of the models (:mod:`ltlmdp.prism.passes.constants`), its formulas expanded by
  their pass (:mod:`ltlmdp.prism.passes.formulas`); :meth:`Scope.expand` replaces names
  by what they stand for

Reward structures (``R{"name"}``, ``R{2}``, ``F^{rew{"name"}<=d}``) are the model's, in
their order of declaration: :meth:`Scope.reward_structure` names the one a property
means, or says why none fits (that property's :class:`~ltlmdp.errors.PropertyError`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ltlmdp.errors import PrismError, PropertyError
from ltlmdp.prism import ast
from ltlmdp.prism.parser import error_at
from ltlmdp.prism.passes import constants as constant_table
from ltlmdp.prism.passes.formulas import expand, expand_formulas
from ltlmdp.prism.props.parse import PropertyFile
from ltlmdp.util import did_you_mean

__all__ = ["Scope"]


class Scope:
    """Names a property may use: variables, constants, formulas and labels of the model
    and of the property file."""

    def __init__(self, pfile: PropertyFile, given: Mapping[str, Any], *,
                 var_types: Mapping[str, str], labels: set[str], consts: Mapping[str, Any],
                 formulas: Mapping[str, ast.Expr], has_valuations: bool,
                 rewards: tuple[str, ...] = ()) -> None:
        self.source = pfile.source
        self.rewards = tuple(rewards)
        self.text = pfile.text
        self.var_types = dict(var_types)
        self.model_labels = set(labels) | {"init"}
        self.model_consts: dict[str, Any] = dict(consts)
        self.model_formulas: dict[str, ast.Expr] = dict(formulas)
        self.has_valuations = has_valuations
        for k in pfile.constants:
            self._clash(k.name, k.pos, "constant")
        for f in pfile.formulas:
            self._clash(f.name, f.pos, "formula")
        # the file's formulas in terms of each other, then of the model's (already expanded)
        self.formulas: dict[str, ast.Expr] = {
            name: expand(e, self.model_formulas)
            for name, e in expand_formulas(pfile.formulas, self.fail).items()}
        self.values: dict[str, Any] = constant_table.evaluate(
            pfile.constants, given, owner="property file", fail=self.fail, source=self.source,
            known=self.model_consts, formulas={**self.model_formulas, **self.formulas},
            kinds={n: "variable of the model" for n in self.var_types})
        self.labels: dict[str, ast.Expr] = {}
        for lab in pfile.labels:
            if lab.name in self.model_labels:
                raise self.fail(f"label \"{lab.name}\" is already a label of the model", lab.pos)
            self.labels[lab.name] = lab.expr

    @classmethod
    def of_model(cls, model, pfile: PropertyFile, given: Mapping[str, Any]) -> "Scope":
        """The scope of a built model: its variables, labels, and the constants and formulas
        of the program it was built from (its valuations' definitions)."""
        from ltlmdp.prism.atoms import definitions

        val = model.valuations
        var_types: dict[str, str] = {}
        consts: dict[str, ast.Literal] = {}
        formulas: dict[str, ast.Expr] = {}
        if val is not None:
            var_types = {n: "bool" if b else "int" for n, b in zip(val.names, val.is_bool)}
            consts, formulas = definitions(model)
        return cls(pfile, given, var_types=var_types, labels=set(model.labels),
                   consts={k: v.value for k, v in consts.items()}, formulas=formulas,
                   has_valuations=val is not None, rewards=model.reward_structures)

    @classmethod
    def of_program(cls, program, pfile: PropertyFile, given: Mapping[str, Any]) -> "Scope":
        """The scope of a checked program (before it is built)."""
        return cls(pfile, given, var_types=program.var_types,
                   labels=set(program.labels) | {"deadlock"}, consts=program.constants,
                   formulas=program.formulas, has_valuations=True,
                   rewards=tuple(r.name for r in program.rewards))

    def fail(self, message: str, pos: ast.Pos | None) -> PrismError:
        """The error at *pos* of the property file."""
        return error_at(message, pos, self.source, self.text)

    def _clash(self, name: str, pos, what: str) -> None:
        if name in self.var_types:
            raise self.fail(f"{what} {name!r} has the name of a variable of the model", pos)
        if name in self.model_consts or name in self.model_formulas:
            kind = "constant" if name in self.model_consts else "formula"
            raise self.fail(f"{what} {name!r} has the name of a {kind} of the model", pos)

    def expand(self, e: ast.Expr, chain: tuple[str, ...] = ()) -> ast.Expr:
        """*e* with formulas and the file's labels expanded and constants substituted;
        an unknown name or label is a :class:`PrismError`."""
        def leaf(node: ast.Expr) -> ast.Expr | None:
            if isinstance(node, ast.Ident):
                n = node.name
                if n in self.formulas:
                    return self.expand(self.formulas[n], chain)
                if n in self.values:
                    return ast.Literal(self.values[n], node.pos)
                if n in self.model_formulas:
                    return self.expand(self.model_formulas[n], chain)
                if n in self.var_types:
                    return None
                if not self.has_valuations and n in self.model_labels:
                    return ast.LabelRef(n, node.pos)   # a label of a model without variables
                names = list(self.var_types) + list(self.values) + list(self.formulas) \
                    + list(self.model_formulas)
                what = ("the model has no variables; its labels are "
                        + ", ".join(f'"{x}"' for x in sorted(self.model_labels))) \
                    if not self.has_valuations else ""
                raise self.fail(f"unknown identifier {n!r}{did_you_mean(n, names)}"
                                + (f" ({what})" if what else ""), node.pos)
            if isinstance(node, ast.LabelRef):
                n = node.name
                if n in self.labels:
                    if n in chain:
                        raise self.fail(f"label \"{n}\" is defined in terms of itself", node.pos)
                    return self.expand(self.labels[n], chain + (n,))
                if n in self.model_labels:
                    return None
                known = sorted(self.model_labels | set(self.labels))
                raise self.fail(f"unknown label \"{n}\"{did_you_mean(n, known)} (labels: "
                                f"{', '.join(known)})", node.pos)
            return None
        return ast.substitute(e, leaf)

    def reward_structure(self, ref: ast.Expr | None, where: str) -> str:
        """The name of the reward structure *ref* means (a :class:`~ltlmdp.prism.ast.LabelRef`
        by name, an int expression by index from 1, None: the first one); *where* names the
        operator in messages. A name the model lacks, an index out of range or a model
        without reward structures is a :class:`~ltlmdp.errors.PropertyError`."""
        from ltlmdp.prism.compile import EvalError, fold

        have = self.rewards
        listed = ", ".join(f'"{r}"' for r in have)
        if not have:
            raise PropertyError(f"{where}: the model has no reward structures (expected a "
                                "rewards ... endrewards block)")
        if ref is None:
            return have[0]
        if isinstance(ref, ast.LabelRef):
            if ref.name not in have:
                raise PropertyError(f'{where}: the model has no reward structure "{ref.name}"'
                                    f"{did_you_mean(ref.name, have)} (its reward structures: "
                                    f"{listed})")
            return ref.name
        try:
            v = fold(self.expand(ref))
        except (EvalError, PrismError) as exc:
            raise PropertyError(f"{where}: the reward structure index {str(ref)!r}: "
                                f"{getattr(exc, 'message', exc)}") from None
        if not isinstance(v, ast.Literal) or isinstance(v.value, bool) or not float(
                v.value).is_integer():
            raise PropertyError(f"{where}: the reward structure index {str(ref)!r} is not an "
                                "integer constant (expected a name in quotes or an index from 1)")
        i = int(v.value)
        if not 1 <= i <= len(have):
            raise PropertyError(f"{where}: reward structure index {i} is out of range (the model "
                                f"has {len(have)}: {listed})")
        return have[i - 1]
