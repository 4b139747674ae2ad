"""Storm's build of a JANI file (the oracle of the JANI tests), from the benchmark harness's runner."""

from __future__ import annotations

from benchmarks.storm_build_runner import build_jani, jani_model


def storm_jani(path, constants: str = ""):
    """(Storm's model built in full, the JANI model with the constants, its properties)."""
    model, props = jani_model(path, constants)
    return build_jani(path, constants), model, props
