"""``ltlmdp check MODEL --prop/--props``: output (one line per property, JSON), exit codes,
selection, constants for the model and the file, errors."""

from __future__ import annotations

import json

import pytest

from clirun import run_cli
from ltlmdp.io import example_path

DICE = str(example_path("dice.pm"))
GRID = str(example_path("grid5x5.drn"))

PROPS = """// dice properties
const int face;
"six": P=? [ F s=7 & d=face ];
"soon": P>=0.1 [ F<=3 s=7 ];
"never": P<=0 [ F s=7 & d=face ];
E [ F<=3 s=7 ];
"""


def test_one_line_per_property_and_the_exit_code(tmp_path):
    f = tmp_path / "dice.props"
    f.write_text(PROPS)
    rc, out, err = run_cli(["check", DICE, "--props", str(f), "--const", "face=6"])
    lines = out.splitlines()
    assert len(lines) == 4, out
    assert lines[0].startswith('"six": P=? [ F s=7 & d=face ]  Result: 0.166666666667')
    assert lines[1].startswith('"soon": P>=0.1 [ F<=3 s=7 ]  Result: true')
    assert lines[2].startswith('"never": P<=0 [ F s=7 & d=face ]  Result: false')
    assert lines[3] == ("E [ F<=3 s=7 ]  Error: not supported: the bounded operator F<=3 inside "
                        "E [ ... ] (PRISM does not support it either)")
    # a property that could not be checked: exit 2 after every result, one line on stderr
    assert rc == 2 and err.strip() == "ltlmdp: 1 of 4 properties could not be checked (1 not supported)"
    # without it: a false Boolean property is a negative verdict (exit 1)
    rc, out, err = run_cli(["check", DICE, "--props", str(f), "--const", "face=6",
                            "--property", "six,soon,never"])
    assert (rc, err) == (1, "") and len(out.splitlines()) == 3
    rc, out, err = run_cli(["check", DICE, "--props", str(f), "--const", "face=6",
                            "--property", "six", "--property", "soon"])
    assert (rc, err) == (0, "") and len(out.splitlines()) == 2


def test_json_output(tmp_path):
    f = tmp_path / "dice.props"
    f.write_text(PROPS)
    rc, out, _ = run_cli(["check", DICE, "--props", str(f), "--const", "face=2", "--json"])
    assert rc == 2
    doc = json.loads(out)
    assert set(doc) >= {"properties", "model", "fair", "timings"}
    props = doc["properties"]
    assert [p["name"] for p in props] == ["six", "soon", "never", None]   # file order
    six, soon, never, rew = props
    assert six["text"] == "P=? [ F s=7 & d=face ]" and six["kind"] == "P"
    assert six["value"] == pytest.approx(1 / 6, abs=1e-12)
    lo, hi = six["bounds"]
    assert lo <= 1 / 6 <= hi and hi - lo < 1e-9 and six["seconds"] >= 0
    assert soon["kind"] == "P>=0.1" and soon["value"] is True
    assert never["kind"] == "P<=0" and never["value"] is False
    assert rew == {"name": None, "text": "E [ F<=3 s=7 ]",
                   "error": "not supported: the bounded operator F<=3 inside E [ ... ] (PRISM "
                            "does not support it either)", "not_supported": True}
    assert doc["model"]["states"] == 13 and doc["model"]["initial_states"] == 1


def test_prop_and_constants_of_model_and_file(tmp_path):
    robot = str(example_path("robot.nm"))
    rc, out, err = run_cli(["check", robot, "--const", "N=4", "--prop", 'Pmax=? [ F "home" ]'])
    assert rc == 0 and "Result: 1" in out, (out, err)
    f = tmp_path / "r.props"
    f.write_text('const int k;\nPmax=? [ F<=k "charger" ]\n')
    rc, out, err = run_cli(["check", robot, "--props", str(f), "--const", "N=4,k=3", "--json"])
    assert rc == 0, err
    (p,) = json.loads(out)["properties"]
    assert 0.0 <= p["value"] <= 1.0
    # the missing constant of the file is named, exit 2
    rc, out, err = run_cli(["check", robot, "--props", str(f), "--const", "N=4"])
    assert rc == 2 and out == "" and "undefined constant k of the property file" in err


def test_labels_of_a_model_without_variables():
    rc, out, err = run_cli(["check", GRID, "--prop", 'Pmax=? [ (G !"trap") & (G F "goal") ]', "--json"])
    assert rc == 0, err
    (p,) = json.loads(out)["properties"]
    rc2, out2, _ = run_cli(["check", GRID, "--ltl", "G !trap & GF goal", "--json"])
    assert p["value"] == pytest.approx(json.loads(out2)["pmax"], abs=1e-9)


def test_cut_at_decided_states_and_build_full():
    prop = "P=? [ s!=2 U s=1 ]"     # decided at s=1 and s=2: the states below them are not built
    rc, out, _ = run_cli(["check", DICE, "--prop", prop, "--json"])
    cut = json.loads(out)
    rc2, out2, _ = run_cli(["check", DICE, "--prop", prop, "--json", "--build-full"])
    full = json.loads(out2)
    assert rc == rc2 == 0
    assert cut["model"]["not_expanded"] == "s = 1 | !s != 2" and full["model"]["not_expanded"] is None
    assert cut["model"]["states"] < full["model"]["states"] == 13
    assert cut["properties"][0]["value"] == pytest.approx(full["properties"][0]["value"], abs=1e-12)
    assert full["properties"][0]["value"] == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize("argv, message", [
    (["--prop", "P=? [ F s=7"], "unexpected end of property file"),
    (["--prop", "P=? [ F s=7 ]; P=? [ F s=1 ]"], "--prop takes one property"),
    (["--prop", "P=? [ F zz=7 ]"], "unknown identifier 'zz'"),
    (["--prop", 'P=? [ F "sevn" ]'], 'unknown label "sevn"'),
    (["--prop", "P=? [ F s+1 ]"], "Boolean"),
    (["--prop", "P=? [ F s=7 ]", "--property", "x"], "--property selects properties of a --props file"),
    (["--prop", "P=? [ F s=7 ]", "--policy-out", "p.json"], "--policy-out applies to --ltl"),
    (["--prop", "P=? [ F s=7 ]", "--pmin"], "--pmin applies to --ltl"),
    (["--ltl", "F x", "--fair"], "--fair applies to PRISM properties"),
    (["--props", "missing.props"], "no such file"),
    (["--prop", "P=? [ F s=7 ]", "--const", "q=1"], "the model has no constant 'q'"),
    (["--prop", "P>=true [ F s=7 ]"], "must be a number"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path):
    rc, out, err = run_cli(["check", DICE, *argv], cwd=tmp_path)
    assert rc == 2 and out == "", (out, err)
    assert len(err.splitlines()) == 1 and message in err, err


def test_selecting_an_unknown_name(tmp_path):
    f = tmp_path / "dice.props"
    f.write_text(PROPS)
    rc, out, err = run_cli(["check", DICE, "--props", str(f), "--const", "face=1", "--property", "sixx"])
    assert rc == 2 and out == "" and "no property named 'sixx'; did you mean 'six'?" in err


def test_a_nested_query_is_one_line_and_exit_2():
    rc, out, err = run_cli(["check", DICE, "--prop", "P=? [ F P=? [ F s=7 ] ]"])
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("ltlmdp: --prop:1:9: 'P=? [ F s = 7 ]' inside "
                                                   "a path formula asks for a value"), err


def test_nested_operators_and_path_quantifiers_from_the_command_line(tmp_path):
    f = tmp_path / "nested.props"
    f.write_text('filter(count, E [ G s<7 ], true);\nP=? [ G P>0 [ F d=6 ] ];\n')
    rc, out, err = run_cli(["check", DICE, "--json", "--props", str(f)])
    assert rc == 0, err
    count, g = json.loads(out)["properties"]
    # a cycle avoiding s=7: from s=0, 1, 3 (1 <-> 3) and 2, 6 (2 <-> 6)
    assert count["value"] == 5 and count["method"] == ["graph"]
    assert g["value"] == pytest.approx(1 / 6) and g["method"] == ["reachability"]
