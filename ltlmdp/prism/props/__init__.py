"""PRISM property files: parsing, and resolution against a model.

The public entry of the property modules (the checking itself is :mod:`checker.props`;
what is supported: ``docs/properties.md``):

- :func:`parse_properties` -- a file's text to a :class:`PropertyFile` (syntax only;
  :mod:`~ltlmdp.prism.props.parse`)
- :func:`read_properties` -- the same from a file
- :func:`resolve` -- a :class:`PropertyFile` and a model to :class:`Resolved` properties:
  names resolved (:mod:`~ltlmdp.prism.props.scope`: the model's variables, constants,
  formulas and labels, the file's constants, formulas and labels), types checked
  (:mod:`~ltlmdp.prism.props.typecheck`), constants folded, step bounds evaluated, the
  default filter PRISM adds made explicit (:mod:`~ltlmdp.prism.props.resolve`)
- :func:`path_to_ltl` -- a path formula to an LTL formula of :mod:`ltlmdp.logic.ast`
  (:mod:`~ltlmdp.prism.props.ltl`)
- :func:`state_values` -- a state formula's values at a model's states
  (:mod:`~ltlmdp.prism.props.values`)
- :func:`terminal_for` -- the states the properties have decided, left unexpanded by the
  builder (:mod:`~ltlmdp.prism.props.terminal`)
- :func:`is_propositional`, :func:`is_state_formula`, :func:`bound_interval` -- what the
  checker asks of a resolved property
- :class:`PropertyError` -- one property that cannot be checked
"""

from ltlmdp.errors import PropertyError
from ltlmdp.prism.props.ltl import EXPANSION_LIMIT, path_to_ltl
from ltlmdp.prism.props.parse import (FILTER_OPS, Property, PropertyFile, parse_properties,
                                      read_properties, write_parser_tables)
from ltlmdp.prism.props.resolve import Resolved, bound_interval, resolve
from ltlmdp.prism.props.terminal import terminal_for
from ltlmdp.prism.props.typecheck import is_propositional, is_state_formula
from ltlmdp.prism.props.values import state_values

__all__ = ["Property", "PropertyFile", "Resolved", "parse_properties", "read_properties",
           "resolve", "path_to_ltl", "is_propositional", "is_state_formula", "write_parser_tables", "FILTER_OPS",
           "EXPANSION_LIMIT", "PropertyError", "state_values", "bound_interval", "terminal_for"]
