"""Storm's build of a JANI file (the oracle of the JANI tests)."""

from __future__ import annotations

import re

import stormpy


def storm_jani(path, constants: str = ""):
    """(Storm's model built in full, the JANI model with the constants, its properties)."""
    model, props = stormpy.parse_jani_model(str(path))
    em = model.expression_manager
    mapping = {}
    for item in filter(None, constants.split(",")):
        name, _, text = item.partition("=")
        if text in ("true", "false"):
            v = em.boolean(text == "true")
        elif re.fullmatch(r"-?[0-9]+", text):
            v = em.integer(int(text))
        else:
            v = em.rational(float(text))
        mapping[model.get_constant(name).expression_variable] = v
    if mapping:
        model = model.define_undefined_constants(mapping)
    model = model.substitute_constants()
    return stormpy.build_model(model), model, props


def parse_constants(text: str) -> dict[str, str]:
    return dict(item.split("=", 1) for item in filter(None, text.split(",")))
