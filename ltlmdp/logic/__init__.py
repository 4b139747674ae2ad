"""LTL front end: syntax tree, parser, normal forms, and a lasso-word evaluator.

parse             -- Spot-syntax text to a :class:`Formula` (caret-located errors)
Formula           -- the frozen, interned formula node; ``str`` prints Spot syntax
Atom, Not, And, Or, Implies, Equiv, Xor, X, F, G, U, W, R, M, TRUE, FALSE -- constructors
nnf               -- negation normal form
negate            -- negation normal form of the negation (for Pmin = 1 - Pmax(!phi))
simplify          -- NNF plus syntactic simplification (FFa = Fa, GFGa = FGa, ...)
evaluate_lasso    -- direct semantics on a lasso word u v^omega (a test oracle)
to_storm          -- the formula in Storm's property syntax (parenthesised, -> W R M ... rewritten)
"""

from ltlmdp.logic.ast import (FALSE, TRUE, And, Atom, Equiv, F, Formula, G, Implies, M, Not, Or,
                              R, U, W, X, Xor)
from ltlmdp.logic.parser import parse
from ltlmdp.logic.semantics import evaluate_lasso
from ltlmdp.logic.storm import storm_property, to_storm
from ltlmdp.logic.transform import negate, nnf, simplify

__all__ = [
    "parse", "Formula", "Atom", "Not", "And", "Or", "Implies", "Equiv", "Xor",
    "X", "F", "G", "U", "W", "R", "M", "TRUE", "FALSE",
    "nnf", "negate", "simplify", "evaluate_lasso", "to_storm", "storm_property",
]
