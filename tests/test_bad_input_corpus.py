"""A generated corpus of bad inputs: every one must end in exit code 2, one line on stderr.

Cases are made from small valid inputs -- a DRN model, a PRISM ``.tra``/``.lab``, a
JSON model, a HOA automaton, a policy written by ``check --policy-out``, a PRISM
property file -- by truncating them at every line (or every few characters, or in the
middle of a property), by replacing one line or
field at a time with a malformed one, and by binary or missing files; plus
malformed LTL formulas (hand-written and valid formulas corrupted), numeric options
out of range and outputs that cannot be written. Each case runs ``ltlmdp`` in this
process (:func:`clirun.run_cli`) under a time limit and must exit with code 2,
print exactly one line on stderr and nothing on stdout, and show no traceback. A
few cases also run the installed console script, to show that it behaves the same.
"""

from __future__ import annotations

import gzip
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

import pytest

from clirun import run_cli

#: seconds one case may take (in this process; start-up is not included)
TIME_LIMIT = 5.0

# ------------------------------------------------------------ valid bases
DRN = """@type: MDP
@parameters

@reward_models

@nr_states
3
@nr_choices
4
@model
state 0 init
\taction go
\t\t1 : 1/2
\t\t2 : 1/2
\taction stay
\t\t0 : 1
state 1 a
\taction x
\t\t1 : 1
state 2 b
\taction x
\t\t0 : 1
"""

TRA = """3 4 5
0 0 1 0.5 go
0 0 2 0.5 go
0 1 0 1 stay
1 0 1 1 x
2 0 0 1 x
"""
LAB = '0="init" 1="a" 2="b"\n0: 0\n1: 1\n2: 2\n'
STA = "(x,y)\n0:(0,0)\n1:(0,1)\n2:(1,0)\n"

JSON_MODEL = {
    "format": "ltlmdp-mdp", "version": 1, "type": "mdp", "initial": 0,
    "labels": {"a": [1], "b": [2]},
    "states": [
        {"id": 0, "choices": [{"action": "go", "successors": {"1": 0.5, "2": 0.5}},
                              {"action": "stay", "successors": {"0": 1}}]},
        {"id": 1, "choices": [{"action": "x", "successors": {"1": 1}}]},
        {"id": 2, "choices": [{"action": "x", "successors": {"0": 1}}]},
    ],
}

HOA = """HOA: v1
States: 2
Start: 0
AP: 1 "a"
acc-name: Buchi
Acceptance: 1 Inf(0)
--BODY--
State: 0 {0}
[0] 0
[!0] 1
State: 1
[0] 0
[!0] 1
--END--
"""

FORMULA = "GF a & G !b"


@dataclass
class Case:
    id: str
    argv: list[str]
    files: dict[str, str | bytes] = field(default_factory=dict)
    expect: str | None = None       # what the one line must say, where a case pins it


CASES: list[Case] = []


def case(cid: str, argv: list[str], files: dict[str, str | bytes] | None = None,
         expect: str | None = None) -> None:
    CASES.append(Case(cid, argv, dict(files or {}), expect))


def _lines(text: str) -> list[str]:
    return text.split("\n")


# ----------------------------------------------------------------- DRN
def _drn_cases() -> None:
    lines = _lines(DRN)
    for k in range(1, len(lines) - 2):  # every proper prefix (the last line is empty)
        case(f"drn-truncated-{k}", ["info", "m.drn"], {"m.drn": "\n".join(lines[:k]) + "\n"})
    bad_transitions = ["1 : x", "1 : 2", "1 : -1/2", "9 : 1", "1 : nan", "1 : inf", "1 :", ": 1",
                       "1 1", "1 : 1/0", "-1 : 1", "1 : 1e400", "x : 1", "1 : 1 : 1", "1.5 : 1"]
    for i, line in enumerate(lines):
        if " : " in line:
            for j, bad in enumerate(bad_transitions):
                text = "\n".join(lines[:i] + ["\t\t" + bad] + lines[i + 1:])
                case(f"drn-transition-{i}-{j}", ["info", "m.drn"], {"m.drn": text})
    header = {"@type: MDP": ["@type: FOO", "@type:", "@type: CTMC"],
              "3": ["abc", "-3", "0", "4", "2", "99999999999999999999"],
              "4": ["x", "5", "3"],
              "@model": ["@modle", ""],
              "": ["p"],
              "state 0 init": ["state 5 init", "state x init", "state", "state 0", "stat 0 init"],
              "state 1 a": ["state 2 a", "state 0 a"],   # a second 'init' is valid (several initial states)
              "\taction go": ["\taction", "\tactoin go"]}
    for old, news in header.items():
        i = lines.index(old)
        for j, new in enumerate(news):
            text = "\n".join(lines[:i] + [new] + lines[i + 1:])
            case(f"drn-line-{i}-{j}", ["info", "m.drn"], {"m.drn": text})
    case("drn-empty", ["info", "m.drn"], {"m.drn": ""})
    case("drn-blank", ["info", "m.drn"], {"m.drn": "  \n\n\t\n"})
    case("drn-nul", ["info", "m.drn"], {"m.drn": DRN.encode()[:40] + b"\x00" + DRN.encode()[40:]})
    case("drn-not-utf8", ["info", "m.drn"], {"m.drn": DRN.encode()[:60] + b"\xff\xfe" + DRN.encode()[60:]})
    case("drn-random-bytes", ["info", "m.drn"], {"m.drn": bytes(range(256)) * 8})
    case("drn-gzip-corrupt", ["info", "m.drn.gz"], {"m.drn.gz": gzip.compress(DRN.encode())[:30]})
    case("drn-gzip-garbage", ["info", "m.drn.gz"], {"m.drn.gz": b"\x1f\x8b" + b"garbage" * 10})
    case("drn-directory", ["info", "d.drn"], {"d.drn/": ""})
    case("drn-missing", ["info", "missing.drn"])
    case("drn-unknown-extension", ["info", "m.txt"], {"m.txt": DRN})
    case("drn-no-extension", ["info", "model"], {"model": DRN})
    case("drn-check", ["check", "m.drn", "--ltl", FORMULA], {"m.drn": DRN.replace("1/2\n", "1/3\n", 1)})
    case("drn-synth", ["synth", "m.drn", "--ltl", FORMULA], {"m.drn": DRN.replace("state 2 b", "state 3 b")})
    case("drn-learn", ["learn", "m.drn", "--ltl", FORMULA], {"m.drn": DRN.replace(" : 1\n", " : 0.9\n")})
    case("drn-convert", ["convert", "m.drn", "out.json"], {"m.drn": DRN.replace("@model", "")})
    case("drn-deadlock", ["info", "m.drn"],
         {"m.drn": DRN.replace("\taction x\n\t\t0 : 1\n", "").replace("@nr_choices\n4", "@nr_choices\n3")})


# ----------------------------------------------------------------- .tra
def _tra_cases() -> None:
    lines = _lines(TRA)
    for k in range(1, len(lines) - 1):
        case(f"tra-truncated-{k}", ["info", "m.tra"], {"m.tra": "\n".join(lines[:k]) + "\n", "m.lab": LAB})
    replacements = {0: ["abc", "3 4", "3 4 5 6", "0 0 0", "3 4 9", "3 9 5", "1000000000 4 5", "-3 4 5"],
                    1: ["x 0 1 0.5 go", "0 0 9 0.5 go", "5 0 1 0.5 go", "0 0 1 1.5 go", "0 0 1 nan go",
                        "0 0 1 go", "0 0 1 0.5 go extra", "0 2 1 0.5 go", "0 0 1 -0.5 go", "0 0 1 0.4 go"],
                    4: ["0 0 1 1 x", "1 1 1 1 x"]}
    for i, news in replacements.items():
        for j, new in enumerate(news):
            text = "\n".join(lines[:i] + [new] + lines[i + 1:])
            case(f"tra-line-{i}-{j}", ["info", "m.tra"], {"m.tra": text, "m.lab": LAB})
    case("tra-no-lab", ["info", "m.tra"], {"m.tra": TRA})
    labs = ["", "init a b\n0: 0\n", '0="init"\n9: 0\n', '0="init"\n0: 7\n', '0="init"\nx: 0\n',
            '0="a"\n0: 0\n', '0="init" junk\n0: 0\n', "\x00"]   # two init states are valid
    for j, lab in enumerate(labs):
        case(f"tra-lab-{j}", ["info", "m.tra"], {"m.tra": TRA, "m.lab": lab})
    stas = ["x,y\n0:(0,0)\n", "(x,y)\n0:(0,0)\n", "(x,y)\n0:(0)\n1:(0,1)\n2:(1,0)\n",
            "(x,y)\n9:(0,0)\n1:(0,1)\n2:(1,0)\n", "(x,y)\n0:0,0\n1:(0,1)\n2:(1,0)\n"]
    for j, sta in enumerate(stas):
        case(f"tra-sta-{j}", ["info", "m.tra"], {"m.tra": TRA, "m.lab": LAB, "m.sta": sta})
    case("tra-deadlock-huge-selfloop", ["info", "m.tra", "--deadlocks", "selfloop"],
         {"m.tra": "1000000000 4 5\n" + "\n".join(lines[1:]), "m.lab": LAB})
    case("tra-binary", ["info", "m.tra"], {"m.tra": b"\x89PNG\r\n\x1a\n" + bytes(100), "m.lab": LAB})


# ---------------------------------------------------------------- JSON
def _json_cases() -> None:
    text = json.dumps(JSON_MODEL)
    for k in range(1, len(text), 17):
        case(f"json-truncated-{k}", ["info", "m.json"], {"m.json": text[:k]})

    def mutated(cid: str, f) -> None:
        doc = json.loads(text)
        f(doc)
        case(f"json-{cid}", ["info", "m.json"], {"m.json": json.dumps(doc)})

    def put(path, value):
        def f(doc):
            obj = doc
            for p in path[:-1]:
                obj = obj[p]
            obj[path[-1]] = value
        return f

    st = ["states"]
    s0c0 = st + [0, "choices", 0]
    for cid, path, value in [
        ("format", ["format"], "mdp"), ("version", ["version"], 2), ("version-str", ["version"], "1"),
        ("type", ["type"], "ctmc"), ("states-dict", st, {}), ("states-empty", st, []),
        ("states-null", st, None), ("state-list", st + [1], [1, 2]), ("id", st + [1, "id"], 5),
        ("unknown-state-key", st + [1, "weird"], 1), ("choices-dict", st + [1, "choices"], {}),
        ("choice-no-successors", s0c0, {"action": "go"}), ("action-int", s0c0 + ["action"], 5),
        ("succ-key", s0c0 + ["successors"], {"x": 1}), ("succ-str", s0c0 + ["successors"], {"1": "abc"}),
        ("succ-big", s0c0 + ["successors"], {"1": 1.5}), ("succ-range", s0c0 + ["successors"], {"9": 1}),
        ("succ-bool", s0c0 + ["successors"], {"1": True}), ("succ-list", s0c0 + ["successors"], {"1": [1]}),
        ("succ-null", s0c0 + ["successors"], {"1": None}), ("succ-half", s0c0 + ["successors"], {"1": 0.5}),
        ("succ-negative", s0c0 + ["successors"], {"1": -0.5, "2": 1.5}),
        ("succ-pairs-dup", s0c0 + ["successors"], [[1, 0.5], [1, 0.5]]),
        ("succ-pairs-short", s0c0 + ["successors"], [[1]]), ("succ-number", s0c0 + ["successors"], 1),
        ("succ-fraction", s0c0 + ["successors"], {"1": "1/0", "2": "1/2"}),
        ("labels-list", ["labels"], ["a"]), ("labels-range", ["labels"], {"a": [9]}),
        ("labels-str", ["labels"], {"a": "x"}), ("labels-bool", ["labels"], {"a": [True]}),
        ("initial-range", ["initial"], 9), ("initial-str", ["initial"], "0"),
        ("initial-bool", ["initial"], True), ("rewards", ["state_rewards"], {"r": [1]}),
        ("unknown-key", ["extra"], 1),
    ]:
        mutated(cid, put(path, value))
    case("json-top-list", ["info", "m.json"], {"m.json": "[1, 2, 3]"})
    case("json-nan", ["info", "m.json"], {"m.json": text.replace("0.5", "NaN", 1)})
    case("json-infinity", ["info", "m.json"], {"m.json": text.replace("0.5", "Infinity", 1)})
    case("json-deep-array", ["info", "m.json"], {"m.json": "[" * 100000 + "]" * 100000})
    case("json-deep-in-state", ["info", "m.json"],
         {"m.json": text.replace('"successors": {"1": 1}', '"successors": ' + "[" * 50000 + "]" * 50000)})
    case("json-huge-int", ["info", "m.json"], {"m.json": text.replace('"initial": 0', '"initial": ' + "9" * 5000)})
    case("json-binary", ["info", "m.json"], {"m.json": b"{\x00}"})


# ----------------------------------------------------------------- HOA
def _hoa_cases() -> None:
    lines = _lines(HOA)
    model = {"m.drn": DRN}
    for k in range(1, len(lines) - 2):
        case(f"hoa-truncated-{k}", ["check", "m.drn", "--hoa", "a.hoa"],
             {**model, "a.hoa": "\n".join(lines[:k]) + "\n"})
    replacements = {0: ["HOA: v2", "HOA:", "HAO: v1"], 1: ["States: x", "States: 1"],
                    2: ["Start: 5", "Start: 0 & 1", "Start:"], 3: ['AP: 2 "a"', "AP: 1 a", 'AP: 99 "a"'],
                    5: ["Acceptance: 1 Inf(1)", "Acceptance: x Inf(0)", "Acceptance: 1 Inf(0",
                        "Acceptance: 1 Foo(0)", "Acceptance: 1 " + "(" * 500 + "Inf(0)" + ")" * 500],
                    7: ["State: 0 {1}", "State: 0 {x}", "State: [0] 0", "State: 7"],
                    8: ["[1] 0", "[0] 0 & 1", "[@x] 0", "[0 1", "[0] 9", "[" + "(" * 500 + "0" + ")" * 500 + "] 0",
                        "[t] 0"],
                    13: ["--ABORT--"]}
    for i, news in replacements.items():
        for j, new in enumerate(news):
            text = "\n".join(lines[:i] + [new] + lines[i + 1:])
            case(f"hoa-line-{i}-{j}", ["check", "m.drn", "--hoa", "a.hoa"], {**model, "a.hoa": text})
    aps20 = " ".join(f'"p{i}"' for i in range(20))
    big = "".join(f"State: {q}\n[t] {(q + 1) % 200}\n" for q in range(200))
    case("hoa-table-too-large", ["check", "m.drn", "--hoa", "a.hoa"],
         {**model, "a.hoa": f"HOA: v1\nStart: 0\nAP: 20 {aps20}\nAcceptance: 1 Inf(0)\n--BODY--\n{big}--END--\n"})
    case("hoa-many-sets", ["check", "m.drn", "--hoa", "a.hoa"],
         {**model, "a.hoa": HOA.replace("Acceptance: 1 Inf(0)", "Acceptance: 100000000 Inf(0)")})
    case("hoa-two-automata", ["check", "m.drn", "--hoa", "a.hoa"], {**model, "a.hoa": HOA + HOA})
    case("hoa-empty", ["check", "m.drn", "--hoa", "a.hoa"], {**model, "a.hoa": ""})
    case("hoa-binary", ["check", "m.drn", "--hoa", "a.hoa"], {**model, "a.hoa": bytes(range(256)) * 4})
    case("hoa-not-utf8", ["check", "m.drn", "--hoa", "a.hoa"], {**model, "a.hoa": HOA.encode() + b"\xc3"})
    case("hoa-directory", ["check", "m.drn", "--hoa", "dir"], {**model, "dir/": ""})
    case("hoa-missing", ["check", "m.drn", "--hoa", "missing.hoa"], model)
    case("hoa-unknown-label", ["check", "m.drn", "--hoa", "a.hoa"], {**model, "a.hoa": HOA.replace('"a"', '"zz"')})
    case("hoa-pmin", ["check", "m.drn", "--hoa", "a.hoa", "--pmin"], {**model, "a.hoa": HOA})
    case("hoa-synth", ["synth", "m.drn", "--hoa", "a.hoa"], {**model, "a.hoa": HOA.replace("{0}", "{2}")})
    case("hoa-learn", ["learn", "m.drn", "--hoa", "a.hoa"], {**model, "a.hoa": HOA.replace("{0}", "{2}")})


# ----------------------------------------------------------------- LTL
BAD_FORMULAS = [
    "", "   ", "(", ")", "a &", "& a", "a & & b", "G", "F", "X", "U a", "a U", "a ->", "-> a", "!(a",
    "a)", "((a)", "a b", "a @ b", "G (a &", '"a', '""', "3x", "a & (b | )", "[] ", "<>", "a xor",
    "a <-> ", "true false", "G F", "a U U b", "a R", "M b", "a W (", "(a) (b)", "a,b", "a;", "a ||",
    "!!", "Fa & (", "a & #b", "a\nb", "a & b)", "G " * 250 + "a", "!" * 10000 + "a",
    "F(a & " * 120 + "b" + ")" * 120, "(a <-> " * 40 + "b" + ")" * 40,
    "zz", "GF a & G !zz", "F goal",
]
VALID_FORMULAS = ["GF a", "G !b", "a U b", "F G a", "GF a & G !b", "(a -> F b) W b", "X X a",
                  "G(a -> X b)", "F a | G b", "!(a R b)"]
CORRUPTIONS = [lambda f: f + " &", lambda f: ")" + f, lambda f: "(" + f, lambda f: f + " U",
               lambda f: f + " a", lambda f: f + " ->", lambda f: "& " + f]


def _ltl_cases() -> None:
    model = {"m.drn": DRN}
    for i, f in enumerate(BAD_FORMULAS):
        case(f"ltl-check-{i}", ["check", "m.drn", "--ltl", f], model)
        if f not in ("zz", "GF a & G !zz", "F goal"):  # translate has no model: those are valid
            case(f"ltl-translate-{i}", ["translate", f])
    for i, f in enumerate(VALID_FORMULAS):
        for j, corrupt in enumerate(CORRUPTIONS):
            case(f"ltl-corrupted-{i}-{j}", ["translate", corrupt(f)])
    case("ltl-file-line", ["translate", "-F", "f.ltl"], {"f.ltl": "GF a\nG (b &\n"})
    case("ltl-file-binary", ["translate", "-F", "f.ltl"], {"f.ltl": b"GF a\n\x00\n"})
    case("ltl-file-directory", ["translate", "-F", "dir"], {"dir/": ""})
    case("ltl-file-missing", ["translate", "-F", "missing.ltl"])
    case("ltl-formula-and-file", ["translate", "GF a", "-F", "f.ltl"], {"f.ltl": "GF a\n"})
    case("ltl-none", ["translate"])
    case("ltl-synth", ["synth", "m.drn", "--ltl", "G (a"], model)
    case("ltl-learn", ["learn", "m.drn", "--ltl", "G (a"], model)
    case("ltl-state-limit", ["translate", "G F a & G F b", "--state-limit", "1"])


# ------------------------------------------------------------- policies
def _policy_cases(base: dict) -> None:
    model = {"m.drn": DRN}
    check = ["check", "m.drn", "--ltl", FORMULA, "--policy", "p.json"]

    def pol(cid: str, f) -> None:
        doc = json.loads(json.dumps(base))
        f(doc)
        case(f"policy-{cid}", check, {**model, "p.json": json.dumps(doc, indent=1)})

    def setter(key, value):
        def f(doc):
            doc[key] = value
        return f

    def entry(k, key, value):
        def f(doc):
            doc["states"][k][key] = value
        return f

    for cid, key, value in [("format", "format", "x"), ("version", "version", 2),
                            ("version-missing", "version", None), ("kind", "kind", "weird"),
                            ("objective", "objective", "pmin"), ("objective-bad", "objective", "max"),
                            ("states-dict", "states", {}), ("automaton-list", "automaton", [])]:
        pol(cid, setter(key, value))
    aut = base["automaton"]
    for cid, key, value in [("aut-states", "states", aut["states"] + 1),
                            ("aut-aps", "aps", list(reversed(aut["aps"])) + ["c"]),
                            ("aut-initial", "initial", aut["initial"] + 1),
                            ("aut-update-shape", "update", aut["update"][:-1]),
                            ("aut-update-str", "update", "x")]:
        pol(cid, lambda doc, key=key, value=value: doc["automaton"].__setitem__(key, value))
    update = [row[:] for row in aut["update"]]
    update[0][0] = (update[0][0] + 1) % aut["states"]
    pol("aut-update-entry", lambda doc: doc["automaton"].__setitem__("update", update))
    for cid, key, value in [("mdp-state-range", "mdp_state", 99), ("mdp-state-negative", "mdp_state", -1),
                            ("mdp-state-str", "mdp_state", "0"), ("mdp-state-float", "mdp_state", 0.5),
                            ("mdp-state-bool", "mdp_state", True), ("aut-state-range", "automaton_state", 99),
                            ("action-unknown", "action", "fly"), ("choice-mismatch", "choice", 7),
                            ("choice-str", "choice", "0")]:
        pol(cid, entry(0, key, value))
    pol("duplicate", lambda doc: doc["states"].append(dict(doc["states"][0])))
    pol("missing-entry", lambda doc: doc["states"].pop())
    pol("entry-not-object", lambda doc: doc["states"].__setitem__(0, [0, 1]))
    pol("entry-missing-field", lambda doc: doc["states"][0].pop("mdp_state"))
    mem = {"format": "ltlmdp-policy", "version": 1, "kind": "memoryless",
           "actions": [{"state": 0, "action": "go"}, {"state": 1, "action": "x"}, {"state": 2, "action": "x"}]}
    for cid, f in [("ml-missing", lambda d: d["actions"].pop()),
                   ("ml-duplicate", lambda d: d["actions"].append({"state": 0, "action": "stay"})),
                   ("ml-range", lambda d: d["actions"][0].__setitem__("state", 9)),
                   ("ml-negative", lambda d: d["actions"][0].__setitem__("state", -1)),
                   ("ml-action", lambda d: d["actions"][0].__setitem__("action", "fly")),
                   ("ml-actions-dict", lambda d: d.__setitem__("actions", {}))]:
        doc = json.loads(json.dumps(mem))
        f(doc)
        case(f"policy-{cid}", check, {**model, "p.json": json.dumps(doc)})
    ctl = {"format": "ltlmdp-policy", "version": 1, "kind": "controller", "aps": ["a"],
           "memory_states": 1, "initial_memory": 0, "update": [[0, 0]],
           "actions": [{"state": 0, "memory": 0, "action": "go"}, {"state": 1, "memory": 0, "action": "x"},
                       {"state": 2, "memory": 0, "action": "x"}]}
    for cid, f in [("ctl-update-shape", lambda d: d.__setitem__("update", [[0]])),
                   ("ctl-update-range", lambda d: d.__setitem__("update", [[0, 5]])),
                   ("ctl-initial", lambda d: d.__setitem__("initial_memory", 3)),
                   ("ctl-memory-zero", lambda d: d.__setitem__("memory_states", 0)),
                   ("ctl-aps-unknown", lambda d: d.__setitem__("aps", ["zz"])),
                   ("ctl-memory-range", lambda d: d["actions"][0].__setitem__("memory", 4)),
                   ("ctl-duplicate", lambda d: d["actions"].append(dict(d["actions"][0]))),
                   ("ctl-unreached-missing", lambda d: d["actions"].pop())]:
        doc = json.loads(json.dumps(ctl))
        f(doc)
        case(f"policy-{cid}", check, {**model, "p.json": json.dumps(doc)})
    for cid, content in [("not-json", "{"), ("empty", ""), ("deep", "[" * 100000 + "]" * 100000),
                         ("binary", b"\x00\x01"), ("top-list", "[]")]:
        case(f"policy-{cid}", check, {**model, "p.json": content})
    case("policy-directory", check[:-1] + ["dir"], {**model, "dir/": ""})
    case("policy-missing", check[:-1] + ["missing.json"], model)
    case("policy-other-formula", ["check", "m.drn", "--ltl", "GF b & G !a", "--policy", "p.json"],
         {**model, "p.json": json.dumps(base)})
    case("policy-pmin", check + ["--pmin"], {**model, "p.json": json.dumps(base)})


# ----------------------------------------------- policies from RL code (arrays)
def _npy(arr, **kw) -> bytes:
    import io

    import numpy as np

    buf = io.BytesIO()
    np.save(buf, arr, **kw)
    return buf.getvalue()


def _npz(**arrays) -> bytes:
    import io

    import numpy as np

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _array_policy_cases() -> None:
    """Array policies (.npy, .npz, .csv) for FORMULA on the DRN base: 3 MDP states (2, 1 and 1
    actions) x 3 automaton states, 2 actions at most."""
    import numpy as np

    from ltlmdp.automata import translate

    aut = translate(FORMULA, degeneralize=True)
    nq = aut.n_states
    model = {"m.drn": DRN}
    check = ["check", "m.drn", "--ltl", FORMULA, "--policy"]
    good_a = np.zeros((3, nq), dtype=np.int64)
    good_q = np.zeros((3 * nq, 2))
    good_p = np.tile([1.0, 0.0], (3 * nq, 1))
    meta = {"format": np.array("ltlmdp-policy"), "version": np.array(1), "objective": np.array("pmax"),
            "automaton_aps": np.array(list(aut.aps)), "automaton_initial": np.array(aut.initial),
            "automaton_update": np.asarray(aut.delta, dtype=np.int64)}
    cols = {"mdp_state": np.repeat(np.arange(3), nq), "automaton_state": np.tile(np.arange(nq), 3)}

    def arr(cid, name, content, extra=()):
        case(f"policy-{cid}", check + [name, *extra], {**model, name: content})

    # .npy
    arr("npy-shape", "p.npy", _npy(np.zeros(3, dtype=np.int64)))
    arr("npy-shape-values", "p.npy", _npy(np.zeros((3, nq, 5))), ["--policy-kind", "q"])
    arr("npy-float-no-kind", "p.npy", _npy(good_q))
    arr("npy-float-as-actions", "p.npy", _npy(good_q.reshape(3, nq, 2)[:, :, 0]), ["--policy-kind", "actions"])
    arr("npy-action-range", "p.npy", _npy(np.full((3, nq), 5)))
    arr("npy-action-negative", "p.npy", _npy(np.full((3, nq), -1)))
    arr("npy-action-second-of-one", "p.npy", _npy(np.ones((3, nq), dtype=np.int64)))
    arr("npy-bool", "p.npy", _npy(np.zeros((3, nq), dtype=bool)))
    arr("npy-object", "p.npy", _npy(np.array([[None] * nq] * 3, dtype=object), allow_pickle=True))
    arr("npy-strings", "p.npy", _npy(np.array([["x"] * nq] * 3)))
    arr("npy-truncated", "p.npy", _npy(good_a)[:-5])
    arr("npy-header-only", "p.npy", _npy(good_a)[:60])
    arr("npy-not-npy", "p.npy", b"not a numpy file at all")
    arr("npy-empty", "p.npy", b"")
    huge = _npy(np.zeros(1, dtype=np.int64)).replace(b"(1,)", b"(10000000000,)")
    arr("npy-huge-header", "p.npy", huge)
    for cid, f in [("nan", lambda a: a.__setitem__((0, 0), np.nan)),
                   ("negative", lambda a: a.__setitem__((0, slice(None)), [1.5, -0.5])),
                   ("sum", lambda a: a.__setitem__((0, 0), 0.9)),
                   ("missing-action", lambda a: a.__setitem__((slice(nq, 3 * nq), slice(None)), [0.5, 0.5]))]:
        p = good_p.copy()
        f(p)
        arr(f"npy-prob-{cid}", "p.npy", _npy(p), ["--policy-kind", "probabilities"])
    q = good_q.copy()
    q[0, 1] = np.nan
    arr("npy-q-nan", "p.npy", _npy(q), ["--policy-kind", "q"])
    q = good_q.copy()
    q[0, 0] = np.inf
    arr("npy-q-inf", "p.npy", _npy(q), ["--policy-kind", "q"])
    for j, t in enumerate(["0", "-1", "nan", "inf", "x"]):
        arr(f"npy-temperature-{j}", "p.npy", _npy(good_q), ["--policy-kind", "q", "--temperature", t])
    arr("npy-temperature-actions", "p.npy", _npy(good_a), ["--temperature", "1"])
    arr("npy-kind-unknown", "p.npy", _npy(good_a), ["--policy-kind", "weird"])
    case("policy-kind-without-policy", ["check", "m.drn", "--ltl", FORMULA, "--policy-kind", "q"], model)
    case("policy-temperature-without-policy", ["check", "m.drn", "--ltl", FORMULA, "--temperature", "1"], model)
    case("policy-kind-with-json", check + ["p.json", "--policy-kind", "q"],
         {**model, "p.json": json.dumps({"format": "ltlmdp-policy", "version": 1, "kind": "memoryless",
                                         "actions": []})})
    arr("npy-other-formula", "p.npy", _npy(np.zeros((3, nq + 1), dtype=np.int64)))
    # .npz
    arr("npz-no-data", "p.npz", _npz(**meta))
    arr("npz-two-data", "p.npz", _npz(actions=good_a, q=good_q))
    arr("npz-unknown-key", "p.npz", _npz(actions=good_a, extra=np.zeros(1)))
    arr("npz-kind-mismatch", "p.npz", _npz(actions=good_a), ["--policy-kind", "q"])
    for cid, key, value in [("version", "version", np.array(2)), ("version-str", "version", np.array("1")),
                            ("format", "format", np.array("x")), ("objective", "objective", np.array("pmin")),
                            ("objective-bad", "objective", np.array("max")),
                            ("aut-initial", "automaton_initial", np.array(aut.initial + 1)),
                            ("aut-aps", "automaton_aps", np.array(["b", "a"])),
                            ("aut-update-shape", "automaton_update", np.zeros((nq + 1, 4), dtype=np.int64)),
                            ("aut-update-float", "automaton_update", np.zeros((nq, 4)))]:
        arr(f"npz-{cid}", "p.npz", _npz(actions=good_a, **{**meta, key: value}))
    upd = np.asarray(aut.delta, dtype=np.int64).copy()
    upd[0, 0] = (upd[0, 0] + 1) % nq
    arr("npz-aut-update-entry", "p.npz", _npz(actions=good_a, **{**meta, "automaton_update": upd}))
    partial = {k: v for k, v in meta.items() if k != "automaton_initial"}
    arr("npz-aut-partial", "p.npz", _npz(actions=good_a, **partial))
    flat = good_a.reshape(-1)
    arr("npz-cols-range", "p.npz", _npz(actions=flat, mdp_state=np.where(np.arange(3 * nq) == 0, 9, cols["mdp_state"]),
                                        automaton_state=cols["automaton_state"]))
    dup_s = cols["mdp_state"].copy()
    dup_q = cols["automaton_state"].copy()
    dup_s[1], dup_q[1] = dup_s[0], dup_q[0]
    arr("npz-cols-duplicate", "p.npz", _npz(actions=flat, mdp_state=dup_s, automaton_state=dup_q))
    arr("npz-cols-missing", "p.npz", _npz(actions=flat[:1], mdp_state=cols["mdp_state"][:1],
                                          automaton_state=cols["automaton_state"][:1]))
    arr("npz-cols-length", "p.npz", _npz(actions=flat, mdp_state=cols["mdp_state"][:-1],
                                         automaton_state=cols["automaton_state"]))
    arr("npz-cols-one", "p.npz", _npz(actions=flat, mdp_state=cols["mdp_state"]))
    arr("npz-cols-float", "p.npz", _npz(actions=flat, mdp_state=cols["mdp_state"] * 1.0,
                                        automaton_state=cols["automaton_state"]))
    arr("npz-temperature-mismatch", "p.npz", _npz(q=good_q, temperature=np.array(0.5)), ["--temperature", "2"])
    arr("npz-temperature-actions", "p.npz", _npz(actions=good_a, temperature=np.array(0.5)))
    arr("npz-not-zip", "p.npz", b"PK\x03\x04 this is not a zip")
    arr("npz-truncated", "p.npz", _npz(actions=good_a)[:100])
    arr("npz-inner-truncated", "p.npz", _npz(actions=good_a).replace(b"(3, 3)", b"(3, 9)"))
    # .csv
    rows = "".join(f"{s},{qq},0\n" for s in range(3) for qq in range(nq))
    vrows = "".join(f"{s},{qq},1,0\n" for s in range(3) for qq in range(nq))
    head = "mdp_state,automaton_state,action\n"
    vhead = "mdp_state,automaton_state,p0,p1\n"
    for cid, text, extra in [
        ("empty", "", []), ("header", "s,q,action\n" + rows, []), ("header-short", "mdp_state,automaton_state\n", []),
        ("fields", head + "0,0\n" + rows, []), ("state-text", head + "x,0,0\n" + rows, []),
        ("action-range", head + rows.replace("2,0,0", "2,0,1").replace("2,1,0", "2,1,1").replace("2,2,0", "2,2,1"), []), ("action-name", head + rows.replace("0,0,0", "0,0,fly", 1), []),
        ("range", head + rows + "7,0,0\n", []), ("duplicate", head + rows + "0,0,0\n", []),
        ("missing", head + rows.split("\n", 1)[1], []), ("values-no-kind", vhead + vrows, []),
        ("values-count", "mdp_state,automaton_state,p0,p1,p2\n" + vrows.replace("\n", ",0\n"), ["--policy-kind", "q"]),
        ("value-text", vhead + vrows.replace("1,0\n", "x,0\n", 1), ["--policy-kind", "q"]),
        ("prob-sum", vhead + vrows.replace("1,0\n", "0.5,0\n", 1), ["--policy-kind", "probabilities"]),
        ("action-as-values", head + rows, ["--policy-kind", "q"]),
        ("binary", b"mdp_state,automaton_state,action\n\x00\x01", []),
        ("too-many-rows", head + rows * 30, []),
    ]:
        arr(f"csv-{cid}", "p.csv", text, extra)


# ------------------------------------------------------ numeric options
def _option_cases() -> None:
    model = {"m.drn": DRN}
    synth = ["synth", "m.drn", "--ltl", FORMULA]
    for opt, values in {"--gamma": ["0", "1", "1.5", "-0.1", "nan", "inf", "abc", ""],
                        "--w-good": ["0", "-1", "inf", "nan", "1e308", "x"],
                        "--w-bad": ["0", "1", "-inf", "-1e308"],
                        "--method": ["bogus"], "--state-limit": ["0", "-5", "abc", "1"]}.items():
        for j, v in enumerate(values):
            case(f"synth-{opt[2:]}-{j}", synth + [opt, v], model)
    case("synth-lp-solver", synth + ["--method", "lp", "--solver", "NOPE"], model)
    learn = ["learn", "m.drn", "--ltl", FORMULA, "--episodes", "2", "--steps", "5"]
    for opt, values in {"--epsilon": ["-0.1", "1.5", "nan"], "--alpha": ["1", "-0.1", "2"],
                        "--gamma": ["0", "1"], "--seed": ["-1", "abc", "1.5"],
                        "--episodes": ["0", "-1", "abc"], "--steps": ["0"], "--rmax-threshold": ["0"],
                        "--pair": ["-1", "99"], "--w-good": ["0", "inf"], "--w-bad": ["0", "5"],
                        "--eval-every": ["0"], "--sweep-every": ["-2"], "--explore": ["greedy"],
                        "--state-limit": ["0", "2"]}.items():
        for j, v in enumerate(values):
            case(f"learn-{opt[2:]}-{j}", learn + [opt, v], model)
    for j, extra in enumerate([["--method", "bogus"], ["--method", "q-rabin", "--lr", "0"],
                               ["--method", "q-rabin", "--lr", "2"], ["--method", "q-limit-reach", "--zeta", "0"],
                               ["--method", "q-limit-reach", "--zeta", "1"], ["--method", "q-limit-reach", "--gamma", "1.5"],
                               ["--method", "q-two-discount", "--gamma-b", "0.99999"],
                               ["--method", "q-rabin", "--gamma", "1"], ["--method", "q-rabin", "--alpha", "0.5"],
                               ["--method", "q-rabin", "--sweep-every", "3"],
                               ["--method", "q-limit-reach", "--explore", "rmax"],
                               ["--method", "q-rabin", "--pair", "7"]]):
        case(f"learn-method-{j}", learn + extra, model)
    for j, m in enumerate(["gridworld:abc", "gridworld:1", "gridworld:-3", "gridworld:100000", "example:nope",
                           "gridworld:"]):
        case(f"model-arg-{j}", ["info", m])
        case(f"model-arg-learn-{j}", ["learn", m, "--ltl", "GF A"])
    case("check-state-limit", ["check", "m.drn", "--ltl", FORMULA, "--state-limit", "1"], model)
    case("check-deadlocks", ["check", "m.drn", "--ltl", FORMULA, "--deadlocks", "bogus"], model)
    case("translate-state-limit", ["translate", "GF a", "--state-limit", "0"])
    case("translate-json-format", ["translate", "GF a", "--json", "--format", "hoa"])
    for j, v in enumerate(["0", "-1", "x"]):
        case(f"demo-size-{j}", ["demo", "gridworld", "--size", v])
    case("demo-seed", ["demo", "gridworld", "--seed", "-1"])
    case("demo-epsilon", ["demo", "gridworld", "--epsilon", "2", "--explore", "epsilon"])
    case("demo-state-limit", ["demo", "gridworld", "--size", "100", "--state-limit", "50"])
    for j, v in enumerate(["0", "-1", "x"]):
        case(f"traffic-runs-{j}", ["demo", "traffic", "--runs", v])
    case("traffic-seed", ["demo", "traffic", "--seed", "-2"])
    case("unknown-command", ["frobnicate"])
    case("unknown-option", ["check", "m.drn", "--ltl", "GF a", "--frob"], model)
    case("missing-ltl", ["check", "m.drn"], model)
    case("ltl-and-hoa", ["check", "m.drn", "--ltl", "GF a", "--hoa", "x.hoa"], model)


# ------------------------------------------------------------- campaigns
def _campaign_cases() -> None:
    good = {"command": "check", "model": "m.drn", "ltl": FORMULA}
    run = ["campaign", "c.json", "--out", "out", "--sequential"]
    for cid, spec in [("top-list", [good]), ("no-jobs", {}), ("jobs-empty", {"jobs": []}),
                      ("extra-top", {"jobs": [good], "x": 1}), ("entry-list", {"jobs": [[1]]}),
                      ("command", {"jobs": [{**good, "command": "fly"}]}),
                      ("no-model", {"jobs": [{"command": "check", "ltl": FORMULA}]}),
                      ("model-int", {"jobs": [{**good, "model": 5}]}),
                      ("ltl-and-hoa", {"jobs": [{**good, "hoa": "a.hoa"}]}),
                      ("no-ltl", {"jobs": [{"command": "check", "model": "m.drn"}]}),
                      ("ltl-empty-list", {"jobs": [{**good, "ltl": []}]}),
                      ("args-str", {"jobs": [{**good, "args": "--pmin"}]}),
                      ("args-json", {"jobs": [{**good, "args": ["--json"]}]}),
                      ("args-unknown-option", {"jobs": [{**good, "args": ["--frob"]}]}),
                      ("args-bad-value", {"jobs": [{**good, "command": "synth", "args": ["--method", "x"]}]}),
                      ("seeds-check", {"jobs": [{**good, "seeds": [1]}]}),
                      ("seeds-negative", {"jobs": [{**good, "command": "learn", "seeds": [-1]}]}),
                      ("seeds-bool", {"jobs": [{**good, "command": "learn", "seeds": [True]}]}),
                      ("seeds-and-arg", {"jobs": [{**good, "command": "learn", "seeds": [1], "args": ["--seed", "2"]}]}),
                      ("grid-not-option", {"jobs": [{**good, "grid": {"pmin": [1]}}]}),
                      ("grid-empty", {"jobs": [{**good, "grid": {"--state-limit": []}}]}),
                      ("grid-object-value", {"jobs": [{**good, "grid": {"--state-limit": [{}]}}]}),
                      ("grid-list", {"jobs": [{**good, "grid": [1]}]}),
                      ("search-check", {"jobs": [{**good, "search": True}]}),
                      ("search-str", {"jobs": [{**good, "command": "synth", "search": "yes"}]}),
                      ("search-gamma", {"jobs": [{**good, "command": "synth", "search": True, "args": ["--gamma", "0.9"]}]}),
                      ("duplicate", {"jobs": [good, good]}), ("unknown-key", {"jobs": [{**good, "when": 1}]}),
                      ("too-many", {"jobs": [{**good, "command": "learn", "seeds": list(range(1000)),
                                              "grid": {"--lr": list(range(200))}}]})]:
        case(f"campaign-{cid}", run, {"m.drn": DRN, "c.json": json.dumps(spec)})
    ok = json.dumps({"jobs": [good]})
    case("campaign-not-json", run, {"c.json": "{"})
    case("campaign-binary", run, {"c.json": b"\x00\x01"})
    case("campaign-missing", run)
    case("campaign-out-file", ["campaign", "c.json", "--out", "f", "--sequential"], {"c.json": ok, "f": "x"})
    case("campaign-timeout-no-isolate", run + ["--timeout", "3"], {"c.json": ok})
    case("campaign-timeout-zero", run + ["--isolate", "--timeout", "0"], {"c.json": ok})
    case("campaign-workers-zero", ["campaign", "c.json", "--out", "out", "--workers", "0"], {"c.json": ok})
    case("campaign-workers-scheduler", ["campaign", "c.json", "--out", "out", "--workers", "2",
                                        "--scheduler", "tcp://127.0.0.1:1"], {"c.json": ok})
    case("campaign-sequential-scheduler", run + ["--scheduler", "tcp://127.0.0.1:1"], {"c.json": ok})
    case("campaign-no-out", ["campaign", "c.json", "--sequential"], {"c.json": ok})


# ------------------------------------------------------- property files
PRISM_MODEL = """mdp
const int N = 3;
module m
  x : [0..N] init 0;
  [go] x<N -> 0.5:(x'=x+1) + 0.5:(x'=x);
  [back] x>0 -> (x'=x-1);
  [] x=N -> true;
endmodule
label "top" = x=N;
"""
PROPS = """const int k;
const double p = 0.5;
label "low" = x<2;
formula half = x>=N/2;
// the top, at most
"reach": Pmax=? [ F "top" ];
"avoid": Pmin=? [ "low" U<=k "top" ];
P>=p [ G F half ];
filter(max, Pmax=? [ X "top" ], "low")
"""
#: per line of PROPS: malformed replacements (syntax, names, types, duplicates)
BAD_PROPS_LINES = {
    0: ["const int k", "const int N = 2;", "const int k = true;", "const bool k = 3;",
        "const int k = k+1;", "const double k = ;", "const float k;"],
    2: ['label "top" = x=1;', 'label "low" = x<2', "label low = x<2;", 'label "low" = x+1;',
        'label "init" = x=0;'],
    3: ["formula half = half;", "formula half = x>= ;", "formula x = 1;", "formula half x>1;"],
    5: ['Pmax=? [ F "top"', 'Pmax=? [ F "nolabel" ]', "Pmax=? [ F y=1 ]", "Pmax=? [ F x+1 ]",
        'P>=true [ F "top" ]', 'Pmax=? [ F<=k/2 "top" ]', 'filter(median, Pmax=? [ F "top" ], true)',
        '"reach": "r2": Pmax=? [ F "top" ]', '"avoid": Pmax=? [ F "top" ]', 'Pmax=? [ F [ "top" ]',
        'Pmax=? [ F "top" ] ]', 'Pmax=? ( F "top" )', 'Pmax=? [ F "top" U ]',
        'Pmax>=0.5 [ F "top" ]', 'filter(max, Pmax=? [ F "top" ], x)', "filter(sum, x>1, true)",
        "Pmax=? [ F x=N+ ]", 'Pmax=? [ F<=k "top" ] + true', "Pmax=? [ F x' = 1 ]",
        'Pmax=? [ F<=true "top" ]', 'Pmax=? [ "low" U[1,true] "top" ]', 'P=?? [ F "top" ]'],
}


def _props_cases() -> None:
    files = {"m.nm": PRISM_MODEL}
    check = ["check", "m.nm", "--props", "p.props", "--const", "k=3"]
    lines = _lines(PROPS)
    for i, alts in BAD_PROPS_LINES.items():
        for j, bad in enumerate(alts):
            text = "\n".join(lines[:i] + [bad] + lines[i + 1:])
            case(f"props-line-{i}-{j}", check, {**files, "p.props": text})
    for i in (5, 6, 7, 8):   # the file cut in the middle of a property
        cut = "\n".join(lines[:i]) + "\n" + lines[i][: len(lines[i]) // 2]
        case(f"props-cut-{i}", check, {**files, "p.props": cut})
    case("props-empty", check, {**files, "p.props": ""})
    case("props-only-declarations", check, {**files, "p.props": "\n".join(lines[:5])})
    case("props-binary", check, {**files, "p.props": b"Pmax=? [ F \x00\xff ]\n"})
    case("props-directory", check, {**files, "p.props/": ""})
    case("props-missing", ["check", "m.nm", "--props", "missing.props"], files)
    full = {**files, "p.props": PROPS}
    case("props-const-missing", check[:-2], full)
    for j, c in enumerate(["k=x", "k=1.5", "k", "z=1", "k=3,k=4", "N=2,N=3"]):
        case(f"props-const-{j}", check[:-1] + [c], full)
    case("props-property-unknown", check + ["--property", "reahc"], full)
    case("props-property-empty", check + ["--property", ""], full)
    case("props-property-with-prop", ["check", "m.nm", "--prop", 'Pmax=? [ F "top" ]', "--property", "x"], files)
    case("props-prop-two", ["check", "m.nm", "--prop", 'Pmax=? [ F "top" ]; Pmin=? [ F "top" ]'], files)
    case("props-prop-empty", ["check", "m.nm", "--prop", ""], files)
    case("props-prop-and-ltl", ["check", "m.nm", "--prop", 'Pmax=? [ F "top" ]', "--ltl", "F top"], files)
    case("props-policy-kind", ["check", "m.nm", "--prop", 'Pmax=? [ F "top" ]', "--policy-kind", "q"], files)
    case("props-property-comma", check + ["--property", "reach,"], full)
    case("props-fair-ltl", ["check", "m.nm", "--ltl", "F top", "--fair"], files)
    case("props-drn-unknown-label", ["check", "m.drn", "--prop", 'Pmax=? [ F "c" ]'], {"m.drn": DRN})
    case("props-drn-variable", ["check", "m.drn", "--prop", "Pmax=? [ F x=1 ]"], {"m.drn": DRN})


# ------------------------------------------------------- PRISM models
_INT_RANGE = "PRISM's 32-bit int range [-2147483648, 2147483647]"
#: (id, file text, extra arguments, the one line expected on stderr)
PRISM_CASES = [
    ("empty", "", [], "m.nm:1:1: the file holds no model: it is empty or only comments (expected a "
     "model type such as mdp or dtmc, then modules)"),
    ("blank", "  \n\n\t\n", [], "m.nm:1:1: the file holds no model: it is empty or only comments "
     "(expected a model type such as mdp or dtmc, then modules)"),
    ("comments", "// a model\n/* to come */\n", [], "m.nm:1:1: the file holds no model: it is empty "
     "or only comments (expected a model type such as mdp or dtmc, then modules)"),
    ("only-type", "dtmc\n", [], "m.nm:1:1: the model has no module (expected at least one module "
     "... endmodule)"),
    ("only-declarations", "mdp\nconst int N = 2;\nlabel \"a\" = true;\n", [],
     "m.nm:1:1: the model has no module (expected at least one module ... endmodule)"),
    ("no-variables", "dtmc\nmodule M [] true -> true; endmodule\n", [],
     "m.nm:2:8: the model has no variables (expected at least one, in a module or global)"),
    ("overflow-constant", "mdp\nconst int c = pow(2, 100000);\nmodule M x : [0..1]; [] c > 5 -> "
     "(x'=1); endmodule\n", [], f"m.nm:2:15: integer overflow: pow(2, 100000) is outside "
     f"{_INT_RANGE} (in the value of constant 'c')"),
    ("overflow-bound", "mdp\nconst int N = 65536;\nmodule M x : [0..N*N]; endmodule\n", [],
     f"m.nm:3:18: integer overflow: 65536 * 65536 is outside {_INT_RANGE} (in the upper bound of 'x')"),
    ("overflow-guard", "dtmc\nmodule M x : [0..50000] init 46339; [] x < 50000 & x*x > 0 -> "
     "(x'=x+1); endmodule\n", [], f"m.nm:2:52: command [] of module M: integer overflow: x * x = "
     f"2147488281 is outside {_INT_RANGE} in state (x=46341)"),
    ("overflow-update", "mdp\nmodule M x : [0..50000] init 46339; [] x < 50000 -> (x'=min(x+1, "
     "x*x)); endmodule\n", [], f"m.nm:2:66: command [] of module M: integer overflow: x * x = "
     f"2147488281 is outside {_INT_RANGE} in state (x=46341)"),
    ("overflow-reward", "mdp\nmodule M x : [0..9]; [] x < 9 -> (x'=x+1); endmodule\nrewards \"r\" "
     "x > 8 : pow(10, x + 1); endrewards\n", [], f"m.nm:3:21: rewards 'r': integer overflow: "
     f"pow(10, x + 1) = 10 ^ 10 is outside {_INT_RANGE} in state (x=9)"),
    ("overflow-floor", "mdp\nmodule M x : [0..9]; [] x < 9 -> (x'=x+1); endmodule\nlabel \"l\" = "
     "floor(x * 1e9) > 0;\n", [], f"m.nm:3:13: label \"l\": integer overflow: floor(x * 1000000000.0) = "
     f"floor(3000000000.0) is outside {_INT_RANGE} in state (x=3)"),
    ("literal-too-big", "mdp\nmodule M x : [0..2147483648]; endmodule\n", [],
     f"m.nm:2:18: the integer 2147483648 is outside {_INT_RANGE} (write 2147483648.0 for a double)"),
    ("const-too-big", "mdp\nconst int N;\nmodule M x : [0..N]; endmodule\n", ["--const", "N=2147483648"],
     f"--const N=2147483648: 2147483648 is outside {_INT_RANGE}"),
]


def _prism_cases() -> None:
    for cid, text, extra, line in PRISM_CASES:
        case(f"prism-{cid}", ["info", "m.nm", *extra], {"m.nm": text}, expect=f"ltlmdp: {line}")
    case("props-empty-file", ["check", "m.nm", "--props", "p.props"],
         {"m.nm": PRISM_MODEL, "p.props": ""},
         expect='ltlmdp: p.props:1: no properties (expected at least one property, e.g. Pmax=? [ F '
                '"goal" ])')
    case("props-comment-only", ["check", "m.nm", "--props", "p.props"],
         {"m.nm": PRISM_MODEL, "p.props": "// to come\n"},
         expect='ltlmdp: p.props:1: no properties (expected at least one property, e.g. Pmax=? [ F '
                '"goal" ])')
    case("props-overflow-constant", ["check", "m.nm", "--props", "p.props"],
         {"m.nm": PRISM_MODEL, "p.props": "const int k = 65536 * 65536;\nPmax=? [ F<=k \"top\" ]\n"},
         expect=f"ltlmdp: p.props:1:15: integer overflow: 65536 * 65536 is outside {_INT_RANGE} (in "
                "the value of constant 'k')")


# ------------------------------------------------------------------ JANI
JANI_MODEL = {
    "jani-version": 1, "name": "t", "type": "mdp", "features": ["derived-operators"],
    "actions": [{"name": "a"}],
    "constants": [{"name": "N", "type": "int", "value": 3}],
    "variables": [
        {"name": "x", "type": {"kind": "bounded", "base": "int", "lower-bound": 0, "upper-bound": "N"},
         "initial-value": 0},
        {"name": "goal", "type": "bool", "transient": True, "initial-value": False}],
    "automata": [{
        "name": "A",
        "locations": [{"name": "l", "transient-values": [
            {"ref": "goal", "value": {"op": "=", "left": "x", "right": "N"}}]}, {"name": "m"}],
        "initial-locations": ["l"],
        "edges": [
            {"location": "l", "action": "a", "guard": {"exp": {"op": "<", "left": "x", "right": "N"}},
             "destinations": [
                 {"location": "l", "probability": {"exp": 0.5},
                  "assignments": [{"ref": "x", "value": {"op": "+", "left": "x", "right": 1}}]},
                 {"location": "m", "probability": {"exp": 0.5}}]},
            {"location": "m", "destinations": [{"location": "l"}]}]}],
    "system": {"elements": [{"automaton": "A"}], "syncs": [{"synchronise": ["a"], "result": "a"}]},
    "properties": [{"name": "p", "expression": {
        "op": "filter", "fun": "max", "states": {"op": "initial"},
        "values": {"op": "Pmax", "exp": {"op": "F", "exp": "goal"}}}}],
}

#: (JSON path as keys, new value or _DELETE, what the one line must say or None)
_DELETE = object()
_EDGE = ["automata", 0, "edges", 0]
_DEST = _EDGE + ["destinations", 0]
JANI_CASES = [
    (["automata"], _DELETE, None),
    (["system"], _DELETE, None),
    (["system", "elements"], _DELETE, "m.jani: system: missing field 'elements' (expected a list of "
                                      "automaton instances)"),
    (["automata", 0, "locations"], _DELETE, None),
    (["automata", 0, "initial-locations"], _DELETE, None),
    (_EDGE + ["destinations"], _DELETE, "m.jani: automata[0].edges[0]: missing field 'destinations' "
                                        "(expected a list of destinations)"),
    (_EDGE + ["location"], _DELETE, None),
    (_DEST + ["location"], _DELETE, None),
    (["variables", 0, "type"], _DELETE, None),
    (["variables", 0, "type", "upper-bound"], _DELETE, None),
    (["constants", 0, "name"], _DELETE, None),
    (["automata", 0, "name"], _DELETE, None),
    (_DEST + ["assignments", 0, "value"], _DELETE, None),
    (["automata"], "A", "m.jani: automata: expected a list of automata, got a string"),
    (["automata", 0], 7, None),
    (_EDGE + ["destinations"], {}, None),
    (_EDGE + ["guard"], 3, "m.jani: automata[0].edges[0].guard: expected an object, got a number"),
    (_EDGE + ["guard", "exp"], "y", "m.jani: automata[0].edges[0].guard.exp: unknown identifier 'y'"),
    (_EDGE + ["guard", "exp"], 1, None),
    (_EDGE + ["guard", "exp"], {"op": "<", "left": "x"}, None),
    (_EDGE + ["guard", "exp"], {"op": "nand", "left": True, "right": True}, None),
    (_EDGE + ["guard", "exp"], [1], None),
    (_DEST + ["probability", "exp"], True, None),
    (_DEST + ["probability"], 0.5, None),
    (_DEST + ["assignments", 0, "ref"], "y", "m.jani: automata[0].edges[0].destinations[0]."
                                            "assignments[0].ref: unknown variable 'y'"),
    (_DEST + ["assignments", 0, "value"], True, None),
    (_DEST + ["assignments", 0, "value"], 0.5, None),
    (_DEST + ["assignments", 0, "index"], "first", None),
    (_DEST + ["location"], "q", None),
    (_EDGE + ["action"], "b", None),
    (["variables", 0, "type"], 7, None),
    (["variables", 0, "type"], "real", None),
    (["variables", 0, "type"], "int", None),
    (["variables", 0, "initial-value"], 9, None),
    (["variables", 0, "type", "lower-bound"], "x", None),
    (["features"], ["arrays"], "m.jani: features[0]: the feature 'arrays' is not supported "
                               "(supported: derived-operators, state-exit-rewards)"),
    (["features"], ["functions"], None),
    (["type"], "ctmc", None),
    (["type"], 1, None),
    (["constants", 0, "value"], "N", None),
    (["constants", 0, "value"], True, None),
    (["system", "syncs", 0, "synchronise"], ["b"], None),
    (["system", "syncs", 0, "synchronise"], ["a", "a"], None),
    (["system", "elements", 0, "automaton"], "B", None),
    (["automata", 0, "locations", 0, "transient-values", 0, "ref"], "x", None),
    (["automata", 0, "initial-locations"], ["z"], None),
    # semantics, found while building: the edge's JSON path and the state
    (_DEST + ["assignments", 0, "value"], {"op": "+", "left": "x", "right": 2},
     "m.jani: automata[0].edges[0].destinations[0].assignments[0]: the update sets 'x' to 4, "
     "outside its range [0..3] in state (x=2, A.location=0)"),
    (_DEST + ["probability", "exp"], 0.6,
     "m.jani: automata[0].edges[0]: the probabilities sum to 1.1 (expected 1 within 1e-09) in "
     "state (x=0, A.location=0)"),
    (_DEST + ["probability", "exp"], {"op": "-", "left": 0.5, "right": "x"}, None),
    (_EDGE + ["guard", "exp"], {"op": "<", "left": {"op": "%", "left": 1, "right": "x"}, "right": 5},
     None),
]


def _jani_with(path: list, value) -> str:
    doc = json.loads(json.dumps(JANI_MODEL))
    node = doc
    for k in path[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return json.dumps(doc, indent=1)


def _jani_cases() -> None:
    text = json.dumps(JANI_MODEL, indent=1)
    for cut in range(0, len(text) - 1, max(1, len(text) // 23)):
        case(f"jani-truncated-{cut}", ["info", "m.jani"], {"m.jani": text[:cut]})
    case("jani-not-utf8", ["info", "m.jani"], {"m.jani": b"\xff\xfe{}"})
    case("jani-array", ["info", "m.jani"], {"m.jani": "[]"})
    for k, (path, value, expect) in enumerate(JANI_CASES):
        what = "delete" if value is _DELETE else "set"
        case(f"jani-{what}-{k}-{'.'.join(map(str, path))}", ["info", "m.jani"],
             {"m.jani": _jani_with(path, value)}, expect=None if expect is None else f"ltlmdp: {expect}")
    case("jani-deadlock-error", ["info", "m.jani", "--deadlocks", "error"], {"m.jani": text})
    case("jani-undefined-constant", ["info", "m.jani"],
         {"m.jani": _jani_with(["constants", 0, "value"], _DELETE)},
         expect="ltlmdp: m.jani: undefined constant N (give its value with --const N=...)")
    case("jani-const-defined", ["info", "m.jani", "--const", "N=2"], {"m.jani": text},
         expect="ltlmdp: m.jani: --const N: the model already defines 'N' (at constants[0].value)")
    case("jani-const-unknown", ["info", "m.jani", "--const", "M=2"], {"m.jani": text})
    case("jani-const-type", ["info", "m.jani", "--const", "N=true"],
         {"m.jani": _jani_with(["constants", 0, "value"], _DELETE)})
    case("jani-props-unknown-name", ["check", "m.jani", "--props", "m.jani", "--property", "q"],
         {"m.jani": text})


# --------------------------------------------------------------- outputs
def _output_cases() -> None:
    model = {"m.drn": DRN}
    check = ["check", "m.drn", "--ltl", FORMULA]
    for cid, out in [("missing-folder", "nofolder/p.json"), ("directory", "dir"), ("empty", "")]:
        case(f"out-policy-{cid}", check + ["--policy-out", out], {**model, "dir/": ""})
        case(f"out-synth-{cid}", ["synth", "m.drn", "--ltl", FORMULA, "--policy-out", out],
             {**model, "dir/": ""})
        case(f"out-learn-{cid}", ["learn", "m.drn", "--ltl", FORMULA, "--policy-out", out],
             {**model, "dir/": ""})
    case("out-json-stdout", check + ["--policy-out", "-", "--json"], model)
    for cid, out in [("extension", "out.txt"), ("stdout", "-"), ("folder", "nofolder/m.json"),
                     ("directory", "dir"), ("tra-lab-directory", "m2.tra")]:
        case(f"out-convert-{cid}", ["convert", "m.drn", out], {**model, "dir/": "", "m2.lab/": ""})
    case("out-plot-file", ["demo", "gridworld", "--plot", "f.png"], {"f.png": "x"})
    case("out-plot-inner-dir", ["demo", "gridworld", "--plot", "plots"], {"plots/learning_curve.png/": ""})


_drn_cases()
_tra_cases()
_json_cases()
_hoa_cases()
_ltl_cases()
_option_cases()
_output_cases()
_campaign_cases()
_props_cases()
_prism_cases()
_jani_cases()
_POLICY_START = len(CASES)


def _base_policy() -> dict:
    """A valid product policy for FORMULA on the DRN base, written by ``check --policy-out``."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        with open(os.path.join(d, "m.drn"), "w") as fh:
            fh.write(DRN)
        rc, _out, err = run_cli(["check", "m.drn", "--ltl", FORMULA, "--policy-out", "p.json"], cwd=d)
        assert rc == 0, err
        with open(os.path.join(d, "p.json")) as fh:
            return json.load(fh)


_policy_cases(_base_policy())
_array_policy_cases()
IDS = [c.id for c in CASES]
assert len(IDS) == len(set(IDS)), "case ids must be unique"


def test_corpus_size():
    assert len(CASES) >= 300
    kinds = {c.id.split("-")[0] for c in CASES}
    assert {"drn", "tra", "json", "hoa", "ltl", "policy", "synth", "learn", "out", "props"} <= kinds


def _materialise(root, files: dict) -> None:
    for name, content in files.items():
        path = os.path.join(root, name.rstrip("/"))
        if name.endswith("/"):
            os.makedirs(path, exist_ok=True)
            continue
        os.makedirs(os.path.dirname(path) or root, exist_ok=True)
        with open(path, "wb") as fh:
            fh.write(content if isinstance(content, bytes) else content.encode("utf-8"))


class _TimeLimit(Exception):
    pass


def _alarm(signum, frame):
    raise _TimeLimit()


@pytest.mark.parametrize("c", CASES, ids=IDS)
def test_bad_input_exits_2_with_one_line(c: Case, tmp_path):
    _materialise(tmp_path, c.files)
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, TIME_LIMIT)
    t0 = time.perf_counter()
    try:
        rc, out, err = run_cli(c.argv, cwd=tmp_path)
    except _TimeLimit:
        pytest.fail(f"{c.id}: no answer within {TIME_LIMIT} s")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    dt = time.perf_counter() - t0
    lines = err.splitlines()
    assert rc == 2, (c.id, rc, err)
    assert "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith("ltlmdp"), (c.id, lines)
    if c.expect is not None:
        assert lines[0] == c.expect, (c.id, lines[0])
    assert out == "", (c.id, out[:200])
    assert dt < TIME_LIMIT


# ---------------------------------------------- the console script itself
SUBPROCESS_CASES = ["drn-transition-12-0", "ltl-check-44", "policy-aut-update-entry", "synth-gamma-2",
                    "out-policy-missing-folder", "hoa-line-7-0", "json-deep-array", "tra-line-0-6"]


@pytest.mark.parametrize("cid", SUBPROCESS_CASES)
def test_console_script_behaves_the_same(cid, tmp_path):
    exe = shutil.which("ltlmdp") or os.path.join(os.path.dirname(sys.executable), "ltlmdp")
    assert os.path.exists(exe), "the ltlmdp console script is not installed"
    c = CASES[IDS.index(cid)]
    _materialise(tmp_path, c.files)
    rc_in, out_in, err_in = run_cli(c.argv, cwd=tmp_path)
    p = subprocess.run([exe, *c.argv], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert (p.returncode, p.stdout, p.stderr) == (rc_in, out_in, err_in) == (2, "", err_in)
    assert len(p.stderr.splitlines()) == 1
