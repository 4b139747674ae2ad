"""The public API says what it does: what ``__all__`` and the package indexes name exists,
the lazily imported names resolve, and every exported exception is in the tree."""

import importlib
import os
import pathlib
import pkgutil
import re
import subprocess
import sys

import pytest

from ltlmdp.errors import (AutomatonError, LimitError, LtlmdpError, ParameterError, PolicyError,
                           PropertyError, StateLimitError)

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGES = ["ltlmdp", "checker", "synth"]
#: optional third-party packages a module may need (its names are then not checked)
OPTIONAL = {"gymnasium", "dask", "distributed", "matplotlib", "stormpy"}
#: exceptions that are signals between two functions, caught by the caller (never raised
#: to a user), so they stay outside the tree of ltlmdp.errors
INTERNAL_SIGNALS = {"ltlmdp.automata.acd.AcdTooLarge", "ltlmdp.prism.compile.EvalError",
                    "ltlmdp.prism.compile.ExprTypeError",
                    "ltlmdp.explore.interface.LenientFailure"}


def _names(packages_only: bool) -> list[str]:
    out = []
    for top in PACKAGES:
        pkg = importlib.import_module(top)
        out.append(top)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{top}."):
            if info.name.endswith("__main__") or (packages_only and not info.ispkg):
                continue
            out.append(info.name)
    return sorted(out)


def _import(name: str):
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] in OPTIONAL:
            pytest.skip(f"{name} needs the optional package {exc.name}")
        raise


@pytest.mark.parametrize("name", _names(packages_only=False))
def test_every_name_in_all_exists(name):
    mod = _import(name)
    listed = getattr(mod, "__all__", None)
    if listed is None:
        assert not [n for n in vars(mod) if not n.startswith("_")
                    and getattr(vars(mod)[n], "__module__", None) == name], \
            f"{name} defines public names but has no __all__"
        return
    assert len(set(listed)) == len(listed), f"{name}.__all__ lists a name twice"
    missing = [n for n in listed if not hasattr(mod, n)]
    assert not missing, f"{name}.__all__ names what the module does not have: {missing}"


#: ``:func:`name```, ``:class:`~pkg.mod.Name``` ... in a docstring
_ROLE = re.compile(r":(?:func|class|data|mod|meth|attr|exc|obj):`~?([A-Za-z_][\w.]*)`")
#: an index line ``name, name -- what it is`` (the plain style of ltlmdp.logic and automata)
_PLAIN = re.compile(r"^\s*(?:-\s+)?([A-Za-z_]\w*(?:\s*,\s*[A-Za-z_]\w*)*)\s+--\s")


def index_names(doc: str) -> set[str]:
    """The names a package docstring's index refers to."""
    names = set(_ROLE.findall(doc))
    for line in doc.splitlines():
        m = _PLAIN.match(line)
        if m:
            names.update(x.strip() for x in m.group(1).split(","))
    return names


def resolves(package, dotted: str) -> bool:
    """Whether *dotted* names something: an attribute (chain) of *package*, or a module
    and attributes of it."""
    parts = dotted.split(".")
    obj = package
    try:
        for p in parts:
            obj = getattr(obj, p)
        return True
    except AttributeError:
        pass
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for p in parts[i:]:
                obj = getattr(obj, p)
        except AttributeError:
            return False
        return True
    return False


def test_the_index_reader_sees_both_styles_and_wrong_names():
    import ltlmdp

    doc = ("- :func:`load_model`, :class:`~ltlmdp.mdp.MDP` -- text\n"
           "parse, nnf   -- text\n- :mod:`ltlmdp.errors` -- the tree\nprose -- not an index\n")
    assert index_names(doc) == {"load_model", "ltlmdp.mdp.MDP", "parse", "nnf", "ltlmdp.errors",
                                "prose"}
    assert resolves(ltlmdp, "load_model") and resolves(ltlmdp, "ltlmdp.mdp.MDP.from_arrays")
    assert not resolves(ltlmdp, "load_models") and not resolves(ltlmdp, "ltlmdp.mdp.Nothing")


@pytest.mark.parametrize("name", _names(packages_only=True))
def test_every_name_of_a_package_index_exists(name):
    pkg = _import(name)
    missing = sorted(n for n in index_names(pkg.__doc__ or "") if not resolves(pkg, n))
    assert not missing, f"the docstring of {name} names what does not exist: {missing}"


def _fresh(code: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=120)


def test_ltlmdp_load_and_save_model_are_the_io_functions_imported_on_first_use():
    r = _fresh("import sys, ltlmdp\n"
               "assert 'numpy' not in sys.modules and 'ltlmdp.io' not in sys.modules\n"
               "import ltlmdp.io\n"
               "assert ltlmdp.load_model is ltlmdp.io.load_model\n"
               "assert ltlmdp.save_model is ltlmdp.io.save_model\n"
               "assert {'load_model', 'save_model'} <= set(dir(ltlmdp))\n")
    assert r.returncode == 0, r.stderr


def test_check_properties_is_exported_without_loading_the_prism_front_end():
    r = _fresh("import sys, checker\n"
               "assert 'checker.props' not in sys.modules, 'import checker loaded checker.props'\n"
               "assert not [m for m in sys.modules if m.startswith('ltlmdp.prism')]\n"
               "from checker import check_properties, PropertyResult\n"
               "import checker.props as p\n"
               "assert check_properties is p.check_properties and PropertyResult is p.PropertyResult\n")
    assert r.returncode == 0, r.stderr


def test_an_unknown_name_is_still_an_attribute_error():
    import checker
    import ltlmdp

    for pkg in (checker, ltlmdp):
        with pytest.raises(AttributeError, match="no attribute 'nothing_here'"):
            pkg.nothing_here  # noqa: B018


@pytest.mark.parametrize("name", _names(packages_only=False))
def test_every_exported_exception_is_in_the_tree(name):
    mod = _import(name)
    outside = [f"{name}.{n}" for n in getattr(mod, "__all__", ())
               if isinstance(getattr(mod, n), type) and issubclass(getattr(mod, n), BaseException)
               and not issubclass(getattr(mod, n), LtlmdpError)
               and f"{getattr(mod, n).__module__}.{n}" not in INTERNAL_SIGNALS]
    assert not outside, f"exceptions outside ltlmdp.errors' tree: {outside}"


def test_property_error_is_in_the_tree_and_keeps_its_fields():
    from ltlmdp.prism import props

    assert props.PropertyError is PropertyError
    assert issubclass(PropertyError, LtlmdpError) and issubclass(PropertyError, ValueError)
    e = PropertyError("filter operator 'x' is not supported", not_supported=True)
    assert str(e) == e.message == "filter operator 'x' is not supported" and e.not_supported
    assert not PropertyError("m").not_supported


def test_state_limit_error_is_a_limit_not_an_automaton_error():
    assert issubclass(StateLimitError, LimitError) and issubclass(LimitError, LtlmdpError)
    assert issubclass(StateLimitError, ValueError) and not issubclass(StateLimitError, AutomatonError)


def test_a_product_over_its_limit_is_a_limit_error():
    from ltlmdp.automata.translate import translate
    from ltlmdp.io import load_model
    from ltlmdp.product import build_product

    with pytest.raises(LimitError):
        build_product(load_model("example:grid5x5"), translate('F "goal"'), limit=3)


@pytest.mark.parametrize("call", ["solve", "search", "learn", "q_learn"])
def test_a_bad_gamma_is_a_parameter_error_everywhere(call):
    import numpy as np

    from ltlmdp.automata.translate import translate
    from ltlmdp.models.gridworld import SADIGH_SPEC, gridworld
    from ltlmdp.product import build_product
    from synth.discounted import solve_discounted
    from synth.env import MDPSimulator, ProductEnv
    from synth.learning import learn
    from synth.qlearning import q_learn
    from synth.rabin_reward import synthesize

    m = gridworld()
    aut = translate(SADIGH_SPEC, degeneralize=True)
    run = {"solve": lambda g: solve_discounted(m, np.zeros(m.n_states), g),
           "search": lambda g: synthesize(build_product(m, aut), schedule=[(g, -10.0)]),
           "learn": lambda g: learn(ProductEnv(MDPSimulator(m), aut), gamma=g),
           "q_learn": lambda g: q_learn(m, aut, episodes=1, steps_per_episode=1, method="q-rabin",
                                        gamma=g)}[call]
    for g in (1.0, 0.0, 1.5, float("nan")):
        with pytest.raises(ParameterError, match=r"discount factor gamma=.* is not in the open "
                                                 r"interval \(0, 1\)") as info:
            run(g)
        assert not isinstance(info.value, PolicyError)


def test_q_learning_methods_that_allow_gamma_one_say_so():
    from ltlmdp.automata.translate import translate
    from ltlmdp.models.gridworld import SADIGH_SPEC, gridworld
    from synth.qlearning import q_learn

    m = gridworld()
    aut = translate(SADIGH_SPEC, degeneralize=True)
    with pytest.raises(ParameterError, match=r"gamma=1.5 is not in the interval \(0, 1\]"):
        q_learn(m, aut, episodes=1, steps_per_episode=1, method="q-limit-reach", gamma=1.5)
