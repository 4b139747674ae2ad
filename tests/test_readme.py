"""The README's examples run as shown."""

import pathlib
import re
import shlex

import pytest

from ltlmdp.cli import main

README = (pathlib.Path(__file__).resolve().parent.parent / "README.md").read_text()


def blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def example_commands():
    out = []
    for block in blocks("sh"):
        for line in block.splitlines():
            if line.startswith("ltlmdp "):
                out.append(line)
    return out


def test_readme_has_exactly_two_setup_commands():
    setup = README.split("## Set up", 1)[1].split("\n## ", 1)[0]
    cmds = [b.strip() for b in re.findall(r"```sh\n(.*?)```", setup, flags=re.S)]
    assert len(cmds) == 2
    assert all(c.startswith("python3 -m venv") for c in cmds)
    assert "ltlmdp demo gridworld" in cmds[0]
    assert cmds[1].endswith("python -m pytest -q")
    ci = (pathlib.Path(__file__).resolve().parent.parent / ".ci" / "run").read_text()
    assert "python -m pytest -q" in ci


@pytest.mark.parametrize("line", example_commands())
def test_readme_shell_examples(line, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # the examples build on each other (pol.json), so run all up to this one
    for earlier in example_commands():
        rc = main(shlex.split(earlier)[1:])
        assert rc == 0, earlier
        if earlier == line:
            break
    assert capsys.readouterr().out


def test_readme_python_example(capsys):
    code = blocks("python")[0]
    exec(compile(code, "README.md", "exec"), {})
    lines = capsys.readouterr().out.split()
    assert lines[-1] == "True"


def test_readme_rl_policy_example(capsys):
    """The README's RL example: plain numpy Q-learning, verified in its last three lines."""
    pytest.importorskip("gymnasium")
    (code,) = [b for b in blocks("python") if "checker.QTable" in b]
    tail = [ln for ln in code.strip().splitlines() if ln.strip()][-3:]
    assert tail[0] == "import checker" and "verify_policy" in tail[1] and tail[2].startswith("print(")
    exec(compile(code, "README.md", "exec"), {})
    assert capsys.readouterr().out.split()[:2] == ["1.0", "True"]


def test_readme_is_short_and_points_only_inside_the_repository():
    root = pathlib.Path(__file__).resolve().parent.parent
    assert len(README.splitlines()) <= 200
    assert "../" not in README
    targets = re.findall(r"\]\(([^)#]+)\)", README)
    assert targets, "the README links its documentation"
    for t in targets:
        if "://" not in t:
            assert (root / t).exists(), t


def test_the_documentation_pages_point_only_inside_the_repository():
    root = pathlib.Path(__file__).resolve().parent.parent
    for page in sorted((root / "docs").glob("*.md")):
        text = page.read_text()
        assert "../shared" not in text, page.name
        for t in re.findall(r"\]\(([^)#]+)\)", text):
            if "://" not in t:
                assert (page.parent / t).exists(), (page.name, t)


def test_readme_learned_return_is_what_learn_reports(capsys, tmp_path, monkeypatch):
    """The README's excerpt of ``learn --json`` (the certified probability beside the
    exact discounted return) is what that command prints."""
    import json
    import math

    monkeypatch.chdir(tmp_path)
    (line,) = [ln for ln in example_commands() if ln.startswith("ltlmdp learn ")]
    assert main(shlex.split(line)[1:]) == 0
    learned = json.loads(capsys.readouterr().out)["learned"]
    (excerpt,) = [b for b in blocks("text") if '"discounted_return"' in b]
    shown = float(re.search(r'"value": ([0-9.]+)', excerpt).group(1))
    lo, hi = (float(x) for x in re.search(r'"bounds": \[([0-9.]+), ([0-9.]+)\]', excerpt).groups())
    ret = learned["discounted_return"]
    assert learned["certified_probability"] == 1.0 and '"certified_probability": 1.0' in excerpt
    assert math.isclose(ret["value"], shown, rel_tol=1e-12)
    assert math.isclose(ret["bounds"][0], lo, rel_tol=1e-12)
    assert math.isclose(ret["bounds"][1], hi, rel_tol=1e-12)
    assert ret["bounds"][0] <= ret["value"] <= ret["bounds"][1] and ret["gamma"] == 0.98
