"""Parse PRISM model files and PRISM expressions into :mod:`ltlmdp.prism.ast`.

The grammar is the package-data file ``prism.lark`` (LALR, tables shipped as
``prism.lark.bin``). It has two start symbols, ``model`` and ``expression``; the
expression sublanguage (``expr`` and below) is meant to be shared by property
files, whose grammar adds its own start symbol and operators on top.

Entry points:

- :func:`parse_model` -- a whole model file's text into a :class:`~ltlmdp.prism.ast.ModelFile`
- :func:`parse_expression` -- one expression (an ``--ltl`` atom, a ``--const`` value, ...)
- :func:`transform_expression` -- a lark subtree of ``expr`` into an AST expression, for
  grammars that extend this one

Syntax errors are :class:`~ltlmdp.errors.PrismError` with the source, 1-based line
and column, and a ``detail`` showing the line with a caret.
"""

from __future__ import annotations

import re
from functools import lru_cache

import lark

from ltlmdp import _lark
from ltlmdp.errors import PrismError
from ltlmdp.prism import ast

__all__ = ["parse_model", "parse_expression", "transform_expression", "caret", "error_at",
           "write_parser_tables"]

#: the grammar, package data beside this module (tables: ``prism.lark.bin``)
GRAMMAR = "prism.lark"
_OPTIONS = {"start": ["model", "expression"], "maybe_placeholders": True}


@lru_cache(maxsize=1)
def _parser() -> lark.Lark:
    return _lark.load_parser("ltlmdp.prism", GRAMMAR, **_OPTIONS)


def write_parser_tables(path: str | None = None) -> None:
    """Rewrite ``prism.lark.bin`` (or *path*) after ``prism.lark`` changed."""
    _lark.write_tables("ltlmdp.prism", GRAMMAR, path, **_OPTIONS)


def caret(text: str, line: int, column: int) -> str:
    """Line *line* of *text* with a caret under *column* (the ``detail`` of an error)."""
    lines = text.split("\n")
    src = lines[line - 1] if 0 < line <= len(lines) else ""
    return f"  {src.expandtabs(1)}\n  {' ' * max(column - 1, 0)}^"


def error_at(message: str, pos: ast.Pos | None, source: str, text: str = "",
             detail: str | None = None) -> PrismError:
    """A :class:`PrismError` at *pos* (None: the file as a whole) of the file *source*
    whose text is *text*, with the caret line as its ``detail`` (then *detail*)."""
    if pos is None:
        return PrismError(message, source=source, detail=detail)
    d = caret(text, pos.line, pos.column) if text else None
    if detail:
        d = f"{d}\n{detail}" if d else detail
    return PrismError(message, source=source, line=pos.line, column=pos.column, detail=d)


def _p(tok) -> ast.Pos | None:
    """The position of a token, or of the first of *items* (tokens or nodes) that has one.

    Rules get their positions from their first token or child, not from lark's
    ``propagate_positions`` (which costs a third of the parse time).
    """
    if isinstance(tok, lark.Token):
        return ast.Pos(tok.line, tok.column)
    if isinstance(tok, (list, tuple)):
        for x in tok:
            p = _p(x)
            if p is not None:
                return p
        return None
    return getattr(tok, "pos", None)


class _Fail(Exception):
    def __init__(self, message: str, pos: ast.Pos | None) -> None:
        super().__init__(message)
        self.pos = pos


class _ToAst(lark.Transformer):
    # ------------------------------------------------------------ expressions
    def int_lit(self, items):
        v = int(items[0])
        if v > ast.INT_MAX:
            raise _Fail(f"the integer {v} is outside {ast.INT_RANGE} (write {v}.0 for a "
                        "double)", _p(items[0]))
        return ast.Literal(v, _p(items[0]))

    def double_lit(self, items):
        return ast.Literal(float(items[0]), _p(items[0]))

    def true_lit(self, items):
        return ast.Literal(True, _p(items))

    def false_lit(self, items):
        return ast.Literal(False, _p(items))

    def ident(self, items):
        return ast.Ident(str(items[0]), _p(items[0]))

    def label_ref(self, items):
        return ast.LabelRef(str(items[0])[1:-1], _p(items[0]))

    def call(self, items):
        name = str(items[0])
        args = tuple(items[1:])
        if name not in ast.FUNCTIONS:
            raise _Fail(f"unknown function {name!r} (expected one of "
                        f"{', '.join(ast.FUNCTIONS)})", _p(items[0]))
        arity = ast.FUNCTIONS[name]
        if arity is None and len(args) < 2:
            raise _Fail(f"{name} needs at least two arguments, got {len(args)}", _p(items[0]))
        if arity is not None and len(args) != arity:
            raise _Fail(f"{name} takes {arity} argument{'s' if arity > 1 else ''}, "
                        f"got {len(args)}", _p(items[0]))
        return ast.Call(name, args, _p(items))

    def neg(self, items):
        return ast.Unary("-", items[0], _p(items))

    def not_(self, items):
        return ast.Unary("!", items[0], _p(items))

    def ite(self, items):
        return ast.Ite(items[0], items[1], items[2], _p(items))

    def _binary(op):  # noqa: N805 - a factory run in the class body
        def rule(self, items):
            return ast.Binary(op, items[0], items[1], _p(items))
        return rule

    implies = _binary("=>")
    iff = _binary("<=>")
    or_ = _binary("|")
    and_ = _binary("&")
    eq = _binary("=")
    ne = _binary("!=")
    lt = _binary("<")
    le = _binary("<=")
    gt = _binary(">")
    ge = _binary(">=")
    add = _binary("+")
    sub = _binary("-")
    mul = _binary("*")
    div = _binary("/")
    power = _binary("^")
    del _binary

    # ---------------------------------------------------------- declarations
    def model_type(self, items):
        return ("type", str(items[0]), _p(items[0]))

    def const_decl(self, items):
        typ, name, value = items
        t = None if typ is None else str(typ)
        if t in ("rate", "prob"):
            t = "double"
        return ast.Constant(str(name), t, value, _p(name))

    def formula_decl(self, items):
        return ast.Formula(str(items[0]), items[1], _p(items[0]))

    def label_decl(self, items):
        return ast.Label(str(items[0])[1:-1], items[1], _p(items[0]))

    def global_decl(self, items):
        return ("global", items[0])

    def range_type(self, items):
        return ("range", items[0], items[1])

    def bool_type(self, items):
        return ("bool", None, None)

    def int_type(self, items):
        return ("int", None, None)

    def clock_type(self, items):
        return ("clock", None, None)

    def var_decl(self, items):
        name, (kind, low, high), init = items
        return ast.Variable(str(name), kind, low, high, init, _p(name))

    def invariant(self, items):
        return ("invariant", items[0], _p(items))

    def module(self, items):
        name, *body = items
        variables = tuple(x for x in body if isinstance(x, ast.Variable))
        commands = tuple(x for x in body if isinstance(x, ast.Command))
        inv = [x for x in body if isinstance(x, tuple)]
        return ast.Module(str(name), variables, commands, _p(name),
                          invariant=inv[0][1] if inv else None)

    def renaming(self, items):
        return (str(items[0]), str(items[1]), _p(items[0]))

    def renamed_module(self, items):
        name, base, *pairs = items
        return ast.RenamedModule(str(name), str(base), tuple(pairs), _p(name))

    def command(self, items):
        bracket, action, guard, updates = items
        return ast.Command(None if action is None else str(action), guard, updates, _p(bracket))

    def updates(self, items):
        return tuple(items)

    def prob_choice(self, items):
        return ast.Update(items[0], items[1], _p(items))

    def sure_choice(self, items):
        return ast.Update(None, items[0], _p(items))

    def bare_choice(self, items):
        e = items[0]
        if not (isinstance(e, ast.Literal) and e.value is True):
            raise _Fail(f"expected an update such as (x'=1) or 'true', or 'probability : "
                        f"update', got {str(e)!r}", e.pos or _p(items))
        return ast.Update(None, (), _p(items))

    def no_change(self, items):
        return ()

    def assignments(self, items):
        return tuple(items)

    def assignment(self, items):
        return ast.Assignment(str(items[0])[:-1], items[1], _p(items[0]))

    def action_reward(self, items):
        bracket, action, guard, value = items
        return ast.RewardItem(True, None if action is None else str(action), guard, value, _p(bracket))

    def state_reward(self, items):
        return ast.RewardItem(False, None, items[0], items[1], _p(items))

    def rewards(self, items):
        name, *rest = items
        return ast.RewardStruct(None if name is None else str(name)[1:-1], tuple(rest), _p(items))

    def init_block(self, items):
        return ("init", items[0], _p(items))

    def model(self, items):
        return items


_BLANKED = re.compile(r'//[^\n]*|/\*.*?\*/|"[^"\n]*"', re.S)
_SYSTEM = re.compile(r"\bsystem\b")


def _system_position(text: str) -> ast.Pos | None:
    """Where ``system`` (outside comments and strings) occurs, if anywhere."""
    if "system" not in text:
        return None
    plain = _BLANKED.sub(lambda m: re.sub(r"[^\n]", " ", m.group()), text)
    m = _SYSTEM.search(plain)
    if m is None:
        return None
    line = plain.count("\n", 0, m.start()) + 1
    return ast.Pos(line, m.start() - (plain.rfind("\n", 0, m.start()) + 1) + 1)


def _model_file(items: list, source: str, text: str, system: ast.Pos | None = None) -> ast.ModelFile:
    if not isinstance(items, list):  # a file with a single item
        items = [items]
    consts, formulas, labels, globs, modules, rewards = [], [], [], [], [], []
    model_type = type_pos = init = None
    init_seen = False
    for it in items:
        if isinstance(it, ast.Constant):
            consts.append(it)
        elif isinstance(it, ast.Formula):
            formulas.append(it)
        elif isinstance(it, ast.Label):
            labels.append(it)
        elif isinstance(it, (ast.Module, ast.RenamedModule)):
            modules.append(it)
        elif isinstance(it, ast.RewardStruct):
            rewards.append(it)
        elif it[0] == "global":
            globs.append(it[1])
        elif it[0] == "type":
            if model_type is not None:
                raise _Fail(f"a second model type {it[1]!r} (the model is already "
                            f"declared {model_type!r} at line {type_pos.line})", it[2])
            model_type, type_pos = it[1], it[2]
        elif it[0] == "init":
            if init_seen:
                raise _Fail("a second init...endinit block (expected at most one)", it[2])
            init, init_seen = it[1], True
    return ast.ModelFile(model_type, tuple(consts), tuple(formulas), tuple(labels), tuple(globs),
                         tuple(modules), tuple(rewards), init, source, type_pos, system, text)


def _syntax_error(exc: Exception, text: str, source: str, what: str) -> PrismError:
    lines = text.split("\n")
    if isinstance(exc, lark.exceptions.UnexpectedCharacters):
        ch = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        line, col, msg = exc.line, exc.column, f"unexpected character {ch!r}"
    elif isinstance(exc, lark.exceptions.UnexpectedToken) and exc.token.type != "$END":
        tok = exc.token
        expected = _expected(exc)
        line, col = tok.line, tok.column
        msg = f"unexpected {str(tok)!r}" + (f" (expected {expected})" if expected else "")
    else:
        line, col = len(lines), len(lines[-1]) + 1
        expected = _expected(exc) if isinstance(exc, lark.exceptions.UnexpectedInput) else ""
        msg = f"unexpected end of {what}" + (f" (expected {expected})" if expected else "")
    return PrismError(msg, source=source, line=line, column=col, detail=caret(text, line, col))


_TOKEN_TEXT = {
    "SEMICOLON": "';'", "RPAR": "')'", "LPAR": "'('", "RSQB": "']'", "LSQB": "'['",
    "COLON": "':'", "COMMA": "','", "EQUAL": "'='", "NAME": "a name", "ENDMODULE": "'endmodule'",
    "ENDREWARDS": "'endrewards'", "ENDINIT": "'endinit'", "__ANON_0": "'->'",
    "INT": "a number", "DOUBLE": "a number", "PRIMED": "x' (a primed variable)",
}


def _expected(exc) -> str:
    exp = getattr(exc, "expected", None) or getattr(exc, "allowed", None) or set()
    names = sorted({_TOKEN_TEXT[t] for t in exp if t in _TOKEN_TEXT})
    if not names or len(names) > 4:
        return ""
    return " or ".join(names)


def parse_model(text: str, *, source: str = "<model>") -> ast.ModelFile:
    """Parse the text of a PRISM model file.

    Only the syntax is checked here; :func:`ltlmdp.prism.passes.check` does the rest.

    Raises
    ------
    PrismError
        With ``source``, ``line``, ``column`` and a caret ``detail``.

    Examples
    --------
    >>> m = parse_model("dtmc module M x : [0..2] init 0; [] x<2 -> (x'=x+1); endmodule")
    >>> m.model_type, m.modules[0].name, str(m.modules[0].commands[0].guard)
    ('dtmc', 'M', 'x < 2')
    """
    system = _system_position(text)
    if system is not None:  # the semantic check refuses it, naming this position
        return ast.ModelFile(None, (), (), (), (), (), (), None, source, None, system, text)
    items = _parse(text, "model", source, "model file")
    try:
        return _model_file(items, source, text)
    except _Fail as exc:
        raise _located(exc, text, source) from None


@lru_cache(maxsize=1)
def _ast_parser() -> lark.Lark:
    """The parser that builds the AST while it parses (:class:`_ToAst` inline)."""
    return _lark.load_parser("ltlmdp.prism", GRAMMAR, transformer=_ToAst(), **_OPTIONS)


def _parse(text: str, start: str, source: str, what: str):
    """The transformed parse of *text* from rule *start*; errors as :class:`PrismError`."""
    try:
        return _ast_parser().parse(text, start=start)
    except _Fail as exc:
        raise _located(exc, text, source) from None
    except lark.exceptions.VisitError as exc:
        if isinstance(exc.orig_exc, _Fail):
            raise _located(exc.orig_exc, text, source) from None
        raise
    except lark.exceptions.LarkError as exc:
        raise _syntax_error(exc, text, source, what) from None


def _located(exc: _Fail, text: str, source: str) -> PrismError:
    return error_at(str(exc), exc.pos, source, text)


def parse_expression(text: str, *, source: str = "<expression>") -> ast.Expr:
    """Parse one PRISM expression.

    Examples
    --------
    >>> str(parse_expression("-x^2 + mod(y, 3) >= 1 & !b"))
    '(-x) ^ 2 + mod(y, 3) >= 1 & !b'
    """
    if not text.strip():
        raise PrismError("empty expression", source=source, line=1, column=1,
                         detail=caret(text, 1, 1))
    return _parse(text, "expression", source, "expression")


def transform_expression(tree: lark.Tree) -> ast.Expr:
    """The AST of a lark subtree produced by the ``expr`` rules of ``prism.lark``."""
    return _ToAst().transform(tree)
