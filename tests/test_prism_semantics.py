"""PRISM semantics of the checker and the builder, on hand-made programs with known models."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from ltlmdp.errors import LabelError, PrismError
from ltlmdp.prism import build, check, expression_mask, parse_model
from ltlmdp.explore import explorer as builder_module
from ltlmdp.explore.index import HashIndex


def program(text: str, consts=None):
    return check(parse_model(textwrap.dedent(text).lstrip("\n"), source="m.nm"), consts)


def model(text: str, consts=None, **kw):
    return build(program(text, consts), **kw)[0]


def rows(m) -> dict:
    """{valuation text: sorted [(action, {successor valuation: probability})]}."""
    out = {}
    for s in range(m.n_states):
        choices = []
        for c in m.choices_of(s):
            succ, prob = m.successors(c)
            choices.append((m.action_names[m.choice_action[c]],
                            {m.valuations.text(int(t)): round(float(p), 12) for t, p in zip(succ, prob)}))
        out[m.valuations.text(s)] = sorted(choices, key=repr)
    return out


# --------------------------------------------------------------- constants
def test_constants_in_any_order_untyped_is_int_and_given_values():
    p = program("""
        const int slot = 2 * sigma;
        const sigma = 3;
        const double p;
        const bool fast;
        module M x : [0..slot] init sigma; [] x > 0 -> p : (x'=x-1) + 1-p : true; endmodule
    """, {"p": "0.25", "fast": "true"})
    assert p.constants == {"slot": 6, "sigma": 3, "p": 0.25, "fast": True}
    assert type(p.constants["slot"]) is int and type(p.constants["p"]) is float
    assert p.variables[0].init == 3 and p.variables[0].high == 6


@pytest.mark.parametrize("text, consts, message", [
    ("const int N; const int K; const double q;", {}, r"undefined constants N, K, q \(give their values "
                                                      r"with --const N=\.\.\.,K=\.\.\.,q=\.\.\.\)"),
    ("const int N;", {"M": "1", "N": "1"}, r"--const M: the model has no constant 'M'"),
    ("const int N = 2;", {"N": "3"}, r"--const N: the model already defines 'N' \(line 1\)"),
    ("const int N;", {"N": "2.5"}, r"N is an int \(expected an integer\)"),
    ("const bool b;", {"b": "1"}, r"b is a bool \(expected true or false\)"),
    ("const N = 0.5;", {}, r"an untyped constant is an int, as in PRISM"),
    ("const int A = B; const int B = A;", {}, r"defined in terms of itself \(A -> B -> A\)"),
    ("const int A = x;", {}, r"depends on variable 'x'"),
])
def test_constant_errors(text, consts, message):
    with pytest.raises(PrismError, match=message):
        program(text + "\nmodule M x : [0..1]; [] true -> true; endmodule", consts)


def test_parse_constant_values():
    from ltlmdp.prism import parse_constant_values

    assert parse_constant_values(["N=6,K=2", "p=0.5"]) == {"N": "6", "K": "2", "p": "0.5"}
    with pytest.raises(PrismError, match="expected NAME=VALUE"):
        parse_constant_values(["N"])
    with pytest.raises(PrismError, match="gives 'N' twice"):
        parse_constant_values(["N=1", "N=2"])


# ------------------------------------------------- formulas and renaming
def test_formulas_are_expanded_before_renaming_and_renaming_is_simultaneous():
    m = model("""
        formula other_free = q2 = 0;
        module P1
            q1 : [0..2];
            [] q1 = 0 & other_free -> (q1'=1);
            [] q1 = 1 -> (q1'=2);
            [] q1 = 2 -> (q1'=0);
        endmodule
        module P2 = P1 [q1=q2, q2=q1] endmodule
    """)
    r = rows(m)
    # P2's copy of the guard reads q1 = 0: each process can start only while the other is idle
    assert ("P1:4", {"[q1=1 & q2=0]": 1.0}) in r["[q1=0 & q2=0]"]
    assert ("P2:4", {"[q1=0 & q2=1]": 1.0}) in r["[q1=0 & q2=0]"]
    # each starts only while the other is idle, so they are never both busy
    assert sorted(r) == ["[q1=0 & q2=0]", "[q1=0 & q2=1]", "[q1=0 & q2=2]", "[q1=1 & q2=0]",
                         "[q1=2 & q2=0]"]
    assert r["[q1=0 & q2=2]"] == [("P2:6", {"[q1=0 & q2=0]": 1.0})]


@pytest.mark.parametrize("text, message", [
    ("module A x : [0..1]; [] true -> true; endmodule\nmodule B = A [y=z] endmodule",
     r"module B = A\[\.\.\.\] must rename A's variable 'x'"),
    ("module B = A [x=y] endmodule", r"renames unknown module 'A'"),
    ("formula f = g; formula g = f;\nmodule A x : [0..1]; [] f -> true; endmodule",
     r"formula 'f' is defined in terms of itself"),
    ("module A x : [0..1]; [] y = 1 -> true; endmodule", r"unknown identifier 'y' in the guard"),
    ("module A x : [0..1]; [] true -> (y'=1); endmodule", r"assigns to 'y', which is no variable"),
    ("module A x : [0..1]; [] true -> (x'=1)&(x'=0); endmodule", r"assigns to 'x' twice"),
    ("module A x : [0..1]; [] true -> (x'=0.5); endmodule", r"is a double"),
    ("module A x : [0..1]; y : [0..1]; endmodule\nmodule B z : [0..1]; [] true -> (x'=1); endmodule",
     r"a variable of module A"),
    ("module A x : [0..1]; [] x -> true; endmodule", r"must be a Boolean expression"),
    ("module A x : int; endmodule", r"unbounded int"),
    ("module A x : [2..1]; endmodule", r"empty range \[2\.\.1\]"),
    ("module A x : [0..1] init 5; endmodule", r"initial value 5 of 'x' is outside its range"),
    ("ctmc\nmodule A x : [0..1]; endmodule", r"model type 'ctmc' is not supported"),
    ("module A x : [0..1]; endmodule\nsystem A endsystem", r"system \.\.\. endsystem is not supported"),
    ("module A x : [0..1] init 0; endmodule\ninit x = 0 endinit", r"has an initial value, but the model has an init"),
    ("label \"init\" = true;\nmodule A x : [0..1]; endmodule", r"label 'init' is reserved"),
    ("const int x = 1;\nmodule A x : [0..1]; endmodule", r"'x' is already declared as a constant"),
])
def test_semantic_errors_name_the_line(text, message):
    with pytest.raises(PrismError, match=message) as err:
        program(text)
    assert err.value.source == "m.nm" and err.value.line is not None


@pytest.mark.parametrize("text, message", [
    ("", "the file holds no model: it is empty or only comments"),
    ("  \n\t\n", "the file holds no model: it is empty or only comments"),
    ("// nothing yet\n/* still nothing */", "the file holds no model: it is empty or only comments"),
    ("dtmc", "the model has no module"),
    ("const int N = 1;\nformula f = N;", "the model has no module"),
    ("mdp\nmodule M [] true -> true; endmodule", "the model has no variables"),
])
def test_degenerate_files_are_one_error_at_a_line(text, message):
    with pytest.raises(PrismError, match=message) as err:
        check(parse_model(text, source="m.nm"))
    assert err.value.source == "m.nm" and err.value.line is not None


def test_a_synchronising_command_may_not_write_a_global():
    text = """
        global g : [0..1];
        module A a : [0..1]; [s] a = 0 -> (a'=1) & (g'=1); endmodule
        module B b : [0..1]; [s] b = 0 -> (b'=1); endmodule
    """
    with pytest.raises(PrismError, match=r"writes global variable 'g', but it synchronises with module B") as err:
        program(text)
    assert err.value.line == 2
    # the same command is fine when no other module has the action
    m = model(text.replace("[s] b = 0", "[t] b = 0"))
    assert m.n_states == 4


# ------------------------------------------------------------ semantics
def test_synchronisation_is_the_product_of_the_enabled_commands():
    m = model("""
        module A
            a : [0..2];
            [s] a = 0 -> 0.5 : (a'=1) + 0.5 : (a'=2);
            [s] a = 0 -> (a'=2);
            [] a > 0 -> (a'=0);
        endmodule
        module B
            b : [0..1];
            [s] b = 0 -> 0.2 : (b'=1) + 0.8 : true;
            [t] b = 1 -> (b'=0);
        endmodule
    """)
    r = rows(m)
    start = r["[a=0 & b=0]"]
    assert start == sorted([
        ("s", {"[a=1 & b=1]": 0.1, "[a=1 & b=0]": 0.4, "[a=2 & b=1]": 0.1, "[a=2 & b=0]": 0.4}),
        ("s", {"[a=2 & b=1]": 0.2, "[a=2 & b=0]": 0.8}),
    ], key=repr)
    # B's [t] needs no partner; A's [s] without B's enabled [s] is no choice
    assert r["[a=0 & b=1]"] == [("t", {"[a=0 & b=0]": 1.0})]
    assert m.n_states == 6


def test_overlapping_guards_are_nondeterminism_and_unmentioned_variables_keep_their_values():
    m = model("""
        module M
            x : [0..3]; y : [0..3] init 2;
            [] x = 0 -> (x'=1);
            [] x < 2 -> (x'=x+2) & (y'=x);
        endmodule
    """)
    r = rows(m)
    assert r["[x=0 & y=2]"] == sorted([("M:3", {"[x=1 & y=2]": 1.0}), ("M:4", {"[x=2 & y=0]": 1.0})], key=repr)
    assert r["[x=1 & y=2]"] == [("M:4", {"[x=3 & y=1]": 1.0})]


def test_updates_to_the_same_state_merge_and_probability_zero_is_no_transition():
    m = model("""
        const double p = 0;
        module M x : [0..2];
            [] x = 0 -> 0.25 : (x'=1) + 0.25 : (x'=1) + 0.5 + p : true + p : (x'=2);
        endmodule
    """)
    r = rows(m)
    assert r["[x=0]"] == [("M:3", {"[x=0]": 0.5, "[x=1]": 0.5})]
    assert m.n_states == 2 and m.n_transitions == 3   # x=1 deadlocks: a self-loop


def test_dtmc_merges_the_choices_of_a_state_uniformly():
    m = model("""
        dtmc
        module M x : [0..3];
            [] x = 0 -> 0.5 : (x'=1) + 0.5 : (x'=2);
            [] x = 0 -> (x'=3);
            [a] x = 0 -> (x'=1);
            [] x > 0 -> true;
        endmodule
        rewards [] x = 0 : 6; [a] x = 0 : 3; x = 1 : 1; endrewards
    """)
    assert m.kind == "dtmc"
    r = rows(m)
    assert r["[x=0]"] == [("a+M:3+M:4", {"[x=1]": 0.5, "[x=2]": round(1 / 6, 12), "[x=3]": round(1 / 3, 12)})]
    # the merged choice's reward is the mean of the choices' rewards (as Storm computes it)
    s0 = int(np.flatnonzero(m.labels["init"])[0])
    assert m.action_rewards["default"][m.row_starts[s0]] == pytest.approx(5.0)
    x1 = int(np.flatnonzero(m.valuations.column("x") == 1)[0])
    assert m.state_rewards["default"][x1] == 1 and m.state_rewards["default"].sum() == 1


def test_init_endinit_gives_several_initial_states_in_valuation_order():
    m = model("""
        module M x : [0..2]; b : bool;
            [] x < 2 -> (x'=x+1);
            [] x = 2 -> (b'=!b);
        endmodule
        init x < 2 endinit
    """)
    assert m.initial_states.tolist() == [0, 1, 2, 3] and m.initial == 0
    assert [m.valuations.text(s) for s in m.initial_states] == ["[!b & x=0]", "[b & x=0]", "[!b & x=1]", "[b & x=1]"]
    assert m.labels["init"].sum() == 4 and m.n_states == 6


def test_globals_and_bool_variables():
    m = model("""
        global g : [0..3] init 1;
        module A a : bool init true; [] a -> (a'=false) & (g'=min(g+2, 3)); endmodule
        module B
            b : [0..0];
            [] g = 3 -> (g'=0);
        endmodule
    """)
    r = rows(m)   # Booleans first, then the others in declaration order (as Storm prints them)
    assert r["[a & g=1 & b=0]"] == [("A:2", {"[!a & g=3 & b=0]": 1.0})]
    assert r["[!a & g=3 & b=0]"] == [("B:5", {"[!a & g=0 & b=0]": 1.0})]


@pytest.mark.parametrize("body, message, line", [
    ("[] x = 0 -> -0.5 : (x'=1) + 1.5 : true;", r"probability -0\.5 of update 1", 3),
    ("[] x = 0 -> 0.5 : (x'=1) + 0.4 : true;", r"probabilities sum to 0\.9", 3),
    ("[] x = 0 -> 0 : (x'=1) + 0 : true;", r"every update has probability 0", 3),
    ("[] x = 0 -> x/0 : (x'=1);", r"probability nan", 3),
    ("[] x < 2 -> (x'=x+2);", r"sets 'x' to 2, outside its range \[0\.\.1\]", 3),
    ("[] x = 0 -> (x'=mod(x, x));", r"mod\(i, n\) with n = 0", 3),
])
def test_semantic_violations_name_the_command_and_the_state(body, message, line):
    text = f"module M\n x : [0..1];\n {body}\nendmodule"
    with pytest.raises(PrismError, match=message) as err:
        model(text)
    assert err.value.line == line and str(err.value).endswith("in state (x=0)")


def test_a_violation_only_in_an_unreachable_state_is_no_error():
    m = model("module M x : [0..1]; [] x = 1 -> 0.5 : (x'=0) + 0.1 : true; [] x = 0 -> true; endmodule")
    assert m.n_states == 1


def test_a_failing_operation_in_a_branch_not_taken_is_no_error():
    m = model("module M x : [0..2] init 1; [] true -> (x' = x > 0 ? mod(4, x) : 0); endmodule")
    assert rows(m)["[x=1]"] == [("M:1", {"[x=0]": 1.0})]


def test_deadlocks_get_a_self_loop_and_a_label_or_are_refused():
    text = "module M x : [0..2]; [] x < 2 -> (x'=x+1); endmodule"
    m = model(text)
    last = int(np.flatnonzero(m.valuations.column("x") == 2)[0])
    assert m.deadlocks_fixed == (last,) and m.labels["deadlock"].tolist() == [s == last for s in range(3)]
    assert m.action_names[m.choice_action[m.row_starts[last]]] == "__deadlock__"
    with pytest.raises(PrismError, match=r"state \(x=2\) has no enabled command: a deadlock"):
        model(text, deadlocks="error")


def test_labels_rewards_actions_and_valuations():
    m = model("""
        const int N = 3;
        formula done = x = N;
        module M x : [0..N];
            [step] !done -> 0.5 : (x'=x+1) + 0.5 : true;
            [] done -> true;
        endmodule
        label "done" = done;
        label "half" = x >= N/2;
        rewards "steps" [step] true : 1; endrewards
        rewards "time" true : 0.5; done : 1; endrewards
    """)
    xs = m.valuations.column("x")
    assert m.labels["done"].tolist() == (xs == 3).tolist()
    assert m.labels["half"].tolist() == (xs >= 1.5).tolist()
    assert m.state_rewards["time"].tolist() == np.where(xs == 3, 1.5, 0.5).tolist()
    steps = m.action_rewards["steps"]
    assert steps.tolist() == [1.0 if m.action_names[a] == "step" else 0.0 for a in m.choice_action]
    assert set(m.action_names) == {"step", "M:5"}
    assert m.valuations.names == ("x",) and m.valuations.definitions["N"] == "3"


def test_expression_atoms_over_variables_formulas_and_constants():
    m = model("""
        const int N = 3;
        formula top = x = N;
        module M x : [0..N]; b : bool; [] x < N -> (x'=x+1) & (b'=!b); [] x = N -> true; endmodule
    """)
    xs, bs = m.valuations.column("x"), m.valuations.column("b").astype(bool)
    assert expression_mask(m, "x >= N - 1 & !b").tolist() == ((xs >= 2) & ~bs).tolist()
    assert expression_mask(m, "top | x = 0").tolist() == ((xs == 3) | (xs == 0)).tolist()
    with pytest.raises(LabelError, match="unknown identifier 'z'"):
        expression_mask(m, "z = 1")
    with pytest.raises(LabelError, match="it is a number"):
        expression_mask(m, "x + 1")
    with pytest.raises(LabelError, match="unexpected"):
        expression_mask(m, "x = = 1")


# ------------------------------------------------- builder's own machinery
BIG = """
    mdp
    const int N = 5;
    module A a : [0..N]; [] a < N -> 0.6 : (a'=a+1) + 0.4 : (a'=max(a-1, 0)); [sync] a = N -> (a'=0); endmodule
    module B = A [a=b] endmodule
    module C c : [0..3]; [sync] true -> (c'=mod(c+1, 4)); [] c = 2 -> (c'=0); endmodule
"""


def _arrays(m):
    return (m.row_starts.tolist(), m.indptr.tolist(), m.succ.tolist(), np.round(m.prob, 14).tolist(),
            m.choice_names(), m.valuations.values.tolist())


def test_hash_index_and_chunks_give_the_same_model_as_the_dense_table(monkeypatch):
    ref = model(BIG)
    assert ref.n_states == 6 * 6 * 4
    monkeypatch.setattr(builder_module, "DENSE_BITS", 0)
    hashed, stats = build(program(BIG))
    assert stats.index == "hash"
    monkeypatch.setattr(builder_module, "CHUNK", 2)
    chunked, stats = build(program(BIG))
    assert stats.chunks > stats.layers
    # numbering may differ: compare the models through their valuations
    assert rows(hashed) == rows(ref) == rows(chunked)


def test_the_hash_index_against_a_dict():
    rng = np.random.default_rng(7)
    idx = HashIndex(4)
    ref: dict[int, int] = {}
    n = 0
    for _ in range(40):
        keys = rng.integers(0, 1 << 40, size=int(rng.integers(1, 3000)))
        keys[rng.integers(0, len(keys), size=len(keys) // 3)] = keys[0]      # duplicates
        ids, new = idx.get_or_add(keys, n)
        for k in new.tolist():
            assert k not in ref
            ref[k] = -1
        for k, i in zip(keys.tolist(), ids.tolist()):
            if ref[k] < 0:
                ref[k] = i
            assert ref[k] == i
        n += len(new)
        assert sorted(ref.values()) == list(range(n))


def test_program_expressions_for_property_files():
    p = program("""
        const int N = 3;
        formula top = x = N;
        module M x : [0..N]; [] x < N -> (x'=x+1); endmodule
    """)
    assert str(p.expression("top & x > N - 2")) == "x = 3 & x > 1"
    assert str(p.expression("x / 2", want="double")) == "x / 2"
    with pytest.raises(PrismError, match="expected a Boolean expression"):
        p.expression("x + 1")
    with pytest.raises(PrismError, match="unknown identifier 'y'") as err:
        p.expression("y = 1", source="props.pctl")
    assert err.value.source == "props.pctl" and err.value.column == 1


def test_built_without_rewards_the_model_is_the_same_but_for_them(tmp_path):
    """``rewards=False`` (what ``check --ltl`` asks for) leaves the reward structures out,
    and a reward that PRISM could not evaluate is then no error, as in Storm; everything
    else is the same model, array for array; ``check`` gives the same answer."""
    import subprocess
    import sys

    from ltlmdp.prism import read_prism

    path = tmp_path / "m.nm"
    path.write_text("""mdp
        const int N = 4;
        module M x : [0..N];
            [step] x < N -> 0.5 : (x'=x+1) + 0.5 : true;
            [back] x > 0 -> (x'=x-1);
            [] x = N -> true;
        endmodule
        label "top" = x = N;
        rewards "steps" [step] true : 1; endrewards
        rewards "odd" true : 1 / (x - N); endrewards
    """)
    with pytest.raises(Exception, match="not finite"):
        read_prism(path)
    m = read_prism(path, rewards=False)
    assert dict(m.state_rewards) == {} and dict(m.action_rewards) == {}
    # check --ltl on the file with the reward PRISM cannot evaluate
    run = subprocess.run([sys.executable, "-m", "ltlmdp", "check", str(path), "--ltl", 'F "top"'],
                         capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.startswith('Pmax[F "top"] = 1'), run.stderr
    path.write_text(path.read_text().replace('rewards "odd" true : 1 / (x - N); endrewards', ""))
    full = read_prism(path)
    assert set(full.action_rewards) == {"steps"}
    for name in ("row_starts", "indptr", "succ", "prob", "choice_action"):
        assert np.array_equal(getattr(m, name), getattr(full, name)), name
    assert m.action_names == full.action_names
    assert np.array_equal(m.valuations.values, full.valuations.values)
    assert {k: v.tolist() for k, v in m.labels.items()} == {k: v.tolist() for k, v in full.labels.items()}
