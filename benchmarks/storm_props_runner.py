"""Check properties of a PRISM-language or JANI model with Storm through stormpy, in its own process.

Usage: ``python -m benchmarks.storm_props_runner MODEL PROPS [N=6,K=2] [--property NAME,...]``

For a ``.jani`` MODEL the properties are the file's own (PROPS is the same file).

Parses the model and the property file, instantiates the constants, builds the model
for the properties (``stormpy.build_model(program, properties)``: Storm then stops
exploring at states that decide them) and checks each property. Prints one JSON
object: ``values`` (property name -> the value at the first initial state, a number
or true/false), ``states``, ``transitions`` and the phase times ``build``/``check``
in seconds. The harness times the whole process, as it does ``ltlmdp check``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("model")
    ap.add_argument("props")
    ap.add_argument("constants", nargs="?", default="")
    ap.add_argument("--property", default=None, help="comma-separated property names")
    args = ap.parse_args(argv)
    import stormpy

    t0 = time.perf_counter()
    names = set(args.property.split(",")) if args.property else None
    if args.model.lower().endswith(".jani"):
        from benchmarks.storm_build_runner import jani_model

        prog, props = jani_model(args.model, args.constants)
        props = [p for p in props if names is None or p.get_name() in names]
    else:
        prog = stormpy.parse_prism_program(args.model)
        with open(args.props, encoding="utf-8") as fh:
            text = fh.read()
        props = stormpy.parse_properties(text, prog, property_filter=names)
        if args.constants:
            prog, props = stormpy.instantiate_constants(prog, args.constants, props)
    model = stormpy.build_model(prog, props)
    t1 = time.perf_counter()
    values = {}
    for p in props:
        res = stormpy.model_checking(model, p)
        s0 = model.initial_states[0]
        qual = res.is_qualitative() if callable(res.is_qualitative) else res.is_qualitative
        v = bool(res.get_truth_values_vector()[s0]) if qual else res.get_value(s0)
        values[p.get_name()] = bool(v) if isinstance(v, bool) else float(v)
    t2 = time.perf_counter()
    json.dump({"values": values, "states": model.nr_states, "transitions": model.nr_transitions,
               "build": t1 - t0, "check": t2 - t1}, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
