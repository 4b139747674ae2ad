"""Constant folding computes each operator once-compiled over its operand types; it
must give exactly what evaluating the whole node gives (values, types, signed zeros,
errors)."""

import itertools
import math
import random

from ltlmdp.prism import ast
from ltlmdp.prism.compile import EvalError, _operator_value, evaluate_constant, fold, typecheck

_rng = random.Random(7)
VALUES = [0, 1, -1, 2, 3, -7, 46341, 65536, 2147483647, -2147483648, 0.5, -2.5, 3.0, 1e300,
          -0.0, 1e-320, float("inf"), True, False]
VALUES += [_rng.randint(-2 ** 31, 2 ** 31 - 1) for _ in range(4)]
VALUES += [_rng.uniform(-1e6, 1e6) for _ in range(4)] + [_rng.randint(-40, 40) for _ in range(4)]
BINARY = ["+", "-", "*", "/", "<", "<=", ">", ">=", "=", "!=", "&", "|", "=>", "<=>"]
CALLS = ["min", "max", "pow", "mod", "log"]


def _outcome(f):
    try:
        return "ok", f()
    except EvalError as exc:
        return "error", exc.message


def _same(a, b):
    if a[0] != b[0]:
        return False
    if a[0] == "error":
        return a[1] == b[1]
    x, y = a[1], b[1]
    if type(x) is not type(y):
        return False
    if isinstance(x, float):
        if math.isnan(x):
            return math.isnan(y)
        return x == y and math.copysign(1, x) == math.copysign(1, y)
    return x == y


def _nodes():
    lit = ast.Literal
    for x, y in itertools.product(VALUES, VALUES):
        for op in BINARY:
            yield ast.Binary(op, lit(x), lit(y))
        for name in CALLS:
            yield ast.Call(name, (lit(x), lit(y)))
    for x in VALUES:
        yield ast.Unary("-", lit(x))
        yield ast.Unary("!", lit(x))
        for name in ("floor", "ceil", "round"):
            yield ast.Call(name, (lit(x),))
    yield ast.Call("min", (lit(1), lit(2), lit(0.5)))


def test_operator_values_are_the_nodes_values():
    checked = 0
    for e in _nodes():
        try:
            typecheck(e, {})
        except Exception:
            continue
        kids = ast.children(e)
        whole = _outcome(lambda: evaluate_constant(e))
        fast = _outcome(lambda: _operator_value(e, kids))
        assert _same(whole, fast), (str(e), whole, fast)
        checked += 1
    assert checked > 5000


def test_folding_a_nested_expression_keeps_its_value_and_errors():
    from ltlmdp.prism.parser import parse_expression

    e = parse_expression("pow(2, 10) * 3 - mod(17, 5) / 4 + (max(1, 2.5) > 2 ? 1 : 0)")
    assert _same(("ok", fold(e).value), ("ok", evaluate_constant(e))) and fold(e).value == 3072.5
    bad = parse_expression("46341 * 46341 + 1")
    whole = _outcome(lambda: evaluate_constant(bad))
    folded = _outcome(lambda: fold(bad))
    assert whole[0] == folded[0] == "error" and whole[1] == folded[1]
