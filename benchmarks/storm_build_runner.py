"""Build one PRISM-language or JANI model with Storm through stormpy, in its own process.

Usage: ``python -m benchmarks.storm_build_runner FILE [N=6,K=2]``

A ``.jani`` file is read by ``stormpy.parse_jani_model`` (:func:`build_jani`, which the
tests use too), the others by ``stormpy.parse_prism_program``.

Prints one JSON object: ``states``, ``choices``, ``transitions`` and ``build``
(seconds of ``stormpy.build_model``, parsing included). The harness times the
whole process, as it does ``ltlmdp info``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time


def jani_model(path, constants: str = ""):
    """(Storm's JANI model of *path* with the *constants* (``N=6,reset=true``) defined and
    substituted, its properties)."""
    import stormpy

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
    return model.substitute_constants(), props


def build_jani(path, constants: str = ""):
    """Storm's full model (no property) of the JANI file *path*."""
    import stormpy

    return stormpy.build_model(jani_model(path, constants)[0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("model")
    ap.add_argument("constants", nargs="?", default="")
    args = ap.parse_args(argv)
    import stormpy

    t0 = time.perf_counter()
    if args.model.lower().endswith(".jani"):
        model = build_jani(args.model, args.constants)
    else:
        prog = stormpy.parse_prism_program(args.model)
        if args.constants:
            prog = stormpy.instantiate_constants(prog, args.constants)[0]
        model = stormpy.build_model(prog)
    t1 = time.perf_counter()
    json.dump({"states": model.nr_states, "choices": model.nr_choices,
               "transitions": model.nr_transitions, "build": t1 - t0}, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
