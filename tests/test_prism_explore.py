"""The PRISM generator behind the explorer: wide states, deep models, init...endinit.

- keys of more than 62 and more than 128 bits build with Storm's sizes (and valuations);
- a deep chain built by the layered search and by the box gives the same model, array for
  array; the automatic strategy takes the box for it; errors of states in the box that are
  not reachable are not reported, and a reachable one is the same error either way;
- ``init ... endinit`` over a box far too large to enumerate, with few solutions, builds
  (with Storm's initial states); one it cannot solve is a one-line error naming the file
  and line.
"""

from __future__ import annotations

import numpy as np
import pytest

from clirun import run_cli
from ltlmdp.errors import PrismError
from ltlmdp.prism import build, check, parse_model
from ltlmdp.prism.generator import PrismGenerator
from test_explore import same  # (one comparison of two built models)


def program(text: str, consts=None, source: str = "m.prism"):
    return check(parse_model(text, source=source), consts)


def storm_sizes(path, consts=""):
    stormpy = pytest.importorskip("stormpy")
    prog = stormpy.parse_prism_program(str(path))
    if consts:
        prog = stormpy.instantiate_constants(prog, consts)[0]
    m = stormpy.build_model(prog)
    return m.nr_states, m.nr_choices, m.nr_transitions, len(m.initial_states)


# ------------------------------------------------------------------ wide keys
WIDE = """
mdp
const int B = {big};
module A
  a : [0..B] init 0; s : [0..3] init 0;
  [] s<3 -> 0.5:(s'=s+1)&(a'=B-a) + 0.5:(s'=s+1);
  [go] s=3 -> (s'=0);
endmodule
module C = A [a=c, s=t] endmodule
module D = A [a=d, s=u] endmodule
module E = A [a=e, s=v] endmodule
label "full" = a=B & c=B;
"""


@pytest.mark.parametrize("big, words", [(2 ** 20, 2), (2 ** 30, 3)])
def test_keys_wider_than_62_and_128_bits_build_with_storms_sizes(tmp_path, big, words):
    text = WIDE.format(big=big)
    path = tmp_path / "wide.nm"
    path.write_text(text)
    p = program(text, source=str(path))
    m, stats = build(p)
    bits = 4 * (max(big, 1).bit_length() + 2)
    assert stats.key_bits == bits and stats.words == words and bits > 64 * (words - 1) - 2
    assert (m.n_states, m.n_choices, m.n_transitions, len(m.initial_states)) == storm_sizes(path)
    vals = m.valuations
    assert vals.values.max() == big and int(m.labels["full"].sum()) == int(
        ((vals.column("a") == big) & (vals.column("c") == big)).sum())
    same(m, build(p, strategy="layered")[0])


def test_egl_and_crowds_keys_of_several_words(bench_data):
    for rel, consts, words in (("egl/egl.prism", {"N": "5", "L": "2"}, 3),
                               ("crowds/crowds.prism", {"TotalRuns": "4", "CrowdSize": "5"}, 2)):
        path = bench_data / "qcomp-dtmc" / rel
        m, stats = build(check(parse_model(path.read_text(), source=str(path)), consts))
        assert stats.words == words
        assert (m.n_states, m.n_choices, m.n_transitions, len(m.initial_states)) == storm_sizes(
            path, ",".join(f"{k}={v}" for k, v in consts.items()))


# ---------------------------------------------------------------- deep models
CHAIN = """
{kind}
const int N = {n};
module chain
  x : [0..N] init 0; y : [0..2] init 0;
  [] x<N -> 0.5:(x'=x+1) + 0.5:(x'=x);
  [] y=1 -> (x'=x+2);
  [] x={bad} -> (x'=x+N);
endmodule
label "done" = x=N;
rewards "steps" true : 1; [] x<N : x; endrewards
"""


@pytest.mark.parametrize("kind", ["dtmc", "mdp"])
def test_the_chain_by_both_strategies_is_one_model(kind):
    # y = 1 is never reached: in the box its command sets x out of range at x >= N-1, and
    # x = -1 is no state: neither is an error
    p = program(CHAIN.format(kind=kind, n=600, bad=-1))
    layered, sl = build(p, strategy="layered")
    boxed, sb = build(p, strategy="box")
    auto, sa = build(p)
    assert (sl.strategy, sb.strategy, sa.strategy) == ("layered", "box", "box")
    assert sl.layers == 601 and layered.n_states == 601
    same(layered, boxed)
    same(layered, auto)
    assert layered.valuations.column("x").tolist() == list(range(601))


def test_a_reachable_error_is_the_same_whichever_strategy():
    p = program(CHAIN.format(kind="dtmc", n=600, bad=450))
    msgs = set()
    for strategy in ("layered", "box", "auto"):
        with pytest.raises(PrismError, match="outside its range") as err:
            build(p, strategy=strategy)
        msgs.add(str(err.value))
    (msg,) = msgs
    assert "to 1050, outside its range [0..600]" in msg and "in state (x=450, y=0)" in msg


def test_deadlocks_refused_alike_with_their_layers_count():
    text = """
    dtmc
    module m x : [0..300] init 0; y : [0..1] init 0;
      [] x<300 & x!=150 -> (x'=x+1);
      [] x=150 & y=0 -> 0.5:(y'=1) + 0.5:(x'=x+1);
    endmodule
    """
    p = program(text)
    msgs = set()
    for strategy in ("layered", "box"):
        with pytest.raises(PrismError, match="has no enabled command") as err:
            build(p, deadlocks="error", strategy=strategy)
        msgs.add(str(err.value))
    (msg,) = msgs
    assert "state (x=150, y=1)" in msg and "(1 in this layer of the breadth-first search" in msg


# ------------------------------------------------------------- init...endinit
def test_init_over_a_huge_box_with_few_solutions(tmp_path):
    text = """
    dtmc
    const int M = 1000000;
    module m
      a : [0..M]; b : [0..M]; c : [0..M]; d : [0..M]; e : [0..M]; f : bool; g : [0..M];
      [] a<5 -> (a'=a+1);
      [] a=5 -> true;
    endmodule
    init a <= 2 & b = a & 3 <= c & c <= 4 & d = c + b & !f & e = 7 & g = d / 2 endinit
    """
    path = tmp_path / "init.pm"
    path.write_text(text)
    p = program(text, source=str(path))
    gen = PrismGenerator(p)
    keys = gen.initial_states(10)
    vals = gen.encoding.values(keys).tolist()
    # (a, b, c, d, e, f, g): g = d / 2 leaves d even
    want = sorted((a, a, c, a + c, 7, 0, (a + c) // 2) for a in range(3) for c in (3, 4) if (a + c) % 2 == 0)
    assert vals == [list(w) for w in want]
    assert 10 ** 36 < gen.encoding.box_size
    m, _ = build(p, limit=100)
    assert m.initial_states.tolist() == list(range(len(want)))
    assert m.n_states == sum(6 - w[0] for w in want)     # a counts up to 5 from each
    assert (m.n_states, m.n_choices, m.n_transitions, len(m.initial_states)) == storm_sizes(path)


def test_init_that_cannot_be_enumerated_says_so(tmp_path):
    path = tmp_path / "hard.pm"
    path.write_text("dtmc\nmodule m\n  x : [0..1000000]; y : [0..1000000];\n"
                    "  [] true -> true;\nendmodule\ninit\n  x * y = 12\nendinit\n")
    code, out, err = run_cli(["info", str(path)])
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert lines[0].startswith(f"ltlmdp: {path}:7:3: init...endinit: cannot enumerate the initial "
                               "states: the constraint on x, y leaves 1,000,002,000,001 valuations")


def test_init_with_more_solutions_than_the_state_limit():
    p = program("dtmc\nmodule m x : [0..1000]; y : [0..1000]; [] true -> true; endmodule\n"
                "init x > 10 endinit\n")
    from ltlmdp.errors import StateLimitError
    with pytest.raises(StateLimitError, match="init...endinit alone has 990,990 solutions"):
        build(p, limit=1000)
