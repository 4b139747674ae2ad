"""The benchmark harness runs end to end on the smallest instance and its answers agree."""

import csv
import json
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent


def test_harness_on_the_paper_gridworld(tmp_path):
    out = tmp_path / "bench"
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks", "run", "--quick", "--only", "gridworld-5",
         "--out", str(out), "--json"],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(proc.stdout)
    by_tool = {r["tool"]: r for r in rows if r["default_file"]}
    check = by_tool["ltlmdp check"]
    assert check["answer"] == 1.0 and check["failed"] == 0
    assert check["wall_median"] > 0 and check["max_rss_mb"] > 0
    assert by_tool["ltlmdp synth pi"]["answer"] == 1.0
    if "storm" in by_tool:
        assert by_tool["storm"]["answer"] == pytest.approx(1.0, abs=1e-6)
        assert check["ratio_vs_storm"] > 0
        # the default file is Storm's own export, and both tools also read our writer's file
        assert check["format"] == "storm"
        assert "Exported by storm" in pathlib.Path(check["file"]).read_text()
        ours = {r["tool"]: r for r in rows if not r["default_file"]}
        assert set(ours) == {"ltlmdp check", "storm"}
        assert ours["ltlmdp check"]["format"] == "ltlmdp" and ours["ltlmdp check"]["answer"] == 1.0
        assert "Exported by ltlmdp" in pathlib.Path(ours["ltlmdp check"]["file"]).read_text()
    with open(out / "results.csv") as fh:
        assert len(list(csv.DictReader(fh))) == len(rows)
    assert (out / "results.md").read_text().startswith("| instance | tool |")
    summary = subprocess.run([sys.executable, "-m", "benchmarks", "summary", str(out)],
                             cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert summary.returncode == 0, summary.stderr
    row = [ln for ln in summary.stdout.splitlines() if ln.startswith("| gridworld-5 |")]
    assert len(row) == (2 if "storm" in by_tool else 1)  # the default file's row comes first
    cells = [c.strip() for c in row[0].strip("|").split("|")]
    assert cells[2] == "25" and cells[14] == "1"
    assert float(cells[4]) == pytest.approx(check["wall_median"], abs=0.01)
    if "storm" in by_tool:
        assert cells[1] == "storm" and cells[15] == "yes"
        assert "ltlmdp's own DRN writer" in summary.stdout


def test_random_instances_have_fractional_pmax():
    from benchmarks.instances import random_labelled_mdp

    import checker
    from ltlmdp.automata import translate
    from ltlmdp.product import build_product

    m = random_labelled_mdp(400, rng=3)
    res = checker.max_probability(build_product(m, translate("GF a & G !b", degeneralize=True)))
    assert not res.probability_one and not res.probability_zero
    assert 0.0 < res.pmax < 1.0


def test_peak_memory_is_the_commands_own_not_the_harness():
    """A child forked from a big process used to inherit its memory high-water mark."""
    import numpy as np

    from benchmarks.harness import run_process

    ballast = np.ones(300 * 2**20 // 8)  # 300 MB in the measuring process
    small = run_process([sys.executable, "-c", "pass"])
    big = run_process([sys.executable, "-c", "import numpy; a = numpy.ones(200 * 2**20 // 8); a.sum()"])
    assert ballast[-1] == 1.0
    assert small.returncode == 0 and big.returncode == 0
    assert small.max_rss_mb < 100
    assert 200 < big.max_rss_mb < 300
    assert small.wall > 0 and small.user >= 0


def test_a_command_over_its_time_limit_is_killed_with_its_children():
    from benchmarks.harness import run_process

    r = run_process([sys.executable, "-c", "import time; time.sleep(30)"], timeout=0.5)
    assert r.returncode == -9
    assert r.wall < 10


def test_build_mode_on_a_small_prism_instance(tmp_path):
    out = tmp_path / "build"
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks", "build", "--quick", "--only", "philosophers-mdp.3",
         "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((out / "build.json").read_text())
    by_tool = {r["tool"]: r for r in rows}
    ours = by_tool["ltlmdp"]
    assert ours["sizes"] == [956, 3342, 3696] and ours["failed"] == 0 and ours["wall_median"] > 0
    row = [ln for ln in proc.stdout.splitlines() if ln.startswith("| philosophers-mdp.3 |")]
    assert len(row) == 1
    if "storm" in by_tool:
        assert by_tool["storm"]["sizes"] == ours["sizes"]
        assert row[0].rstrip().endswith("| yes |")
        assert ours["ratio_vs_storm"] > 0
    again = subprocess.run([sys.executable, "-m", "benchmarks", "build-summary", str(out)],
                           cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and row[0] in again.stdout


def test_the_generated_philosophers_match_the_shipped_four(bench_data):
    from benchmarks.bench_build import fit_exponent, phil_nofair
    from ltlmdp.prism import build, check, parse_model

    text = phil_nofair(4, (bench_data / "models" / "phil-nofair5.nm").read_text())
    m, _ = build(check(parse_model(text)))
    e = [x for x in json.loads((bench_data / "manifest.json").read_text())
         if x["model"] == "models/phil-nofair4.nm"][0]
    assert (m.n_states, m.n_choices, m.n_transitions) == (e["states"], e["choices"], e["transitions"])
    assert {"hungry", "eat"} <= set(m.labels)
    assert abs(fit_exponent([(10, 1.0), (100, 10.0), (1000, 100.0)]) - 1.0) < 1e-12


def test_learners_comparison_is_one_campaign(tmp_path):
    """``python -m benchmarks learners``: one campaign, its rows give the table and the plot."""
    pytest.importorskip("distributed")
    out = tmp_path / "bl"
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks", "learners", "--quick", "--only", "gridworld-5", "--seeds", "2",
         "--episodes", "20", "--eval-every", "2000", "--out", str(out), "--json"],
        capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["campaign"]["ok"] == report["campaign"]["jobs"] == 8  # 4 learners x 2 seeds
    rows = {r["method"]: r for r in report["rows"]}
    assert set(rows) == {"algorithm1", "q-rabin", "q-limit-reach", "q-two-discount"}
    spec = json.loads((out / "campaign.json").read_text())
    assert spec["jobs"][0]["grid"]["--method"] == list(rows)
    lines = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    for m, r in rows.items():
        mine = [x["result"]["learned"]["certified_probability"] for x in lines if x["params"]["--method"] == m]
        assert r["seeds"] == 2 and r["certified_mean"] == sum(mine) / 2
    assert (out / "learners.md").exists() and (out / "learners.csv").exists()


def test_summary_compares_the_lp_policys_certified_probability_with_pis():
    from benchmarks.summary import summarize

    def row(inst, tool, answer, **kw):
        return {"instance": inst, "tool": tool, "answer": answer, "mdp_states": 10,
                "product_states": 20_000, "default_file": True, "wall_median": 1.0, **kw}

    rows = [row("a", "ltlmdp synth pi", 0.5), row("a", "ltlmdp synth lp", 0.5 + 1e-12, ratio_vs_pi=2.0),
            row("b", "ltlmdp synth pi", 0.5), row("b", "ltlmdp synth lp", 0.4, ratio_vs_pi=3.0)]
    text = summarize(rows)
    assert "synth lp / synth pi up to 110,000 product states (2 instances): at most 3.00" in text
    assert "within 1e-09 of synth pi's on 1 of 2 instances (largest difference 0.1); differs on b" in text
    assert "on 2 of 2" in summarize(rows[:2] + [row("b", "ltlmdp synth pi", 0.4), rows[3]])


def test_props_mode_on_a_small_qcomp_instance(tmp_path, bench_data):
    out = tmp_path / "props"
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks", "props", "--quick", "--only", "consensus.2 K=2: c2",
         "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((out / "props.json").read_text())
    by_tool = {r["tool"]: r for r in rows}
    ours = by_tool["ltlmdp"]
    assert ours["states"] == 272 and ours["reference"] == "49/128" and ours["correct"]
    assert abs(ours["value"] - 49 / 128) <= 1e-12 and ours["wall_median"] > 0
    assert "matches the exact reference on 1 of 1 instances" in proc.stdout
    if "storm" in by_tool:
        assert by_tool["storm"]["correct"] and ours["ratio_vs_storm"] > 0
    again = subprocess.run([sys.executable, "-m", "benchmarks", "props-summary", str(out)],
                           cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and "| consensus.2 K=2: c2 |" in again.stdout


def test_harness_says_when_a_peer_is_missing(tmp_path, monkeypatch, capsys):
    from benchmarks import __main__ as harness
    from benchmarks import instances

    monkeypatch.setattr(instances, "have_mdptoolbox", lambda: False)
    code = harness.main(["run", "--quick", "--only", "gridworld-5", "--tools", "ltlmdp check",
                         "--out", str(tmp_path / "bench")])
    err = capsys.readouterr().err
    assert code == 0
    assert "pymdptoolbox is not installed (pip install pymdptoolbox); its columns stay empty" in err
    assert "Storm is not installed" not in err or not instances.have_stormpy()


def test_docs_page_sections_are_replaced_one_at_a_time(tmp_path):
    from benchmarks.docs import HEADER, describe_run, run_info, write_section

    page = tmp_path / "benchmarks.md"
    write_section(page, "build", "## Build\n\nfirst")
    write_section(page, "props", "## Props\n\nsecond")
    write_section(page, "build", "## Build\n\nthird")
    text = page.read_text()
    assert text.startswith(HEADER.rstrip("\n"))
    assert "first" not in text and text.index("third") < text.index("second")
    assert text.count("<!-- BEGIN build -->") == 1 and text.count("<!-- END props -->") == 1
    info = run_info("python -m benchmarks build")
    line = describe_run(info)
    assert info["commit"] and info["commit"] in line and "cores" in line
    assert describe_run(None).startswith("Run: not recorded")


def test_docs_mode_writes_the_sections_of_a_results_folder(tmp_path):
    from benchmarks import docs

    folder = tmp_path / "run"
    folder.mkdir()
    docs.save_run_info(folder, ["prism-tests"])
    (folder / "prism-tests.md").write_text("| folder | properties |\n|---|---|\n| x | 1 |\n")
    page = tmp_path / "page.md"
    assert docs.main([str(folder), "--out", str(page)]) == 0
    text = page.read_text()
    assert "<!-- BEGIN prism-tests -->" in text and "| x | 1 |" in text
    assert "python -m benchmarks prism-tests" in text
    assert docs.main([str(tmp_path / "missing"), "--out", str(page)]) == 2


def test_lp_mode_times_the_lp_and_pi_on_the_same_problem_and_writes_its_section(tmp_path):
    """``python -m benchmarks lp`` on one small dense row and one grid product: both
    methods ran in their own processes, their values agree, the section is written."""
    from benchmarks import bench_lp, docs

    folder = tmp_path / "run"
    folder.mkdir()
    docs.save_run_info(folder, ["lp"])
    rows = bench_lp.bench([("dense", 300, 0.9), ("grid", 10, 0.99)], 1, 300.0, folder,
                          lambda msg: None)
    assert [r["instance"] for r in rows] == ["dense-300", "grid-10"]
    for r in rows:
        assert "error" not in r, r
        assert r["lp_seconds"] > 0 and r["pi_seconds"] > 0 and r["ratio_lp_pi"] > 0
        assert r["lp_status"] == "optimal" and r["solver"]
        assert r["lp_pi_difference"] <= 1e-9 and r["lp_raw_error"] <= 1e-3
    assert rows[0]["states"] == 300 and rows[0]["choices"] == 1200
    page = tmp_path / "page.md"
    assert docs.main([str(folder), "--out", str(page)]) == 0
    text = page.read_text()
    assert "<!-- BEGIN lp -->" in text and "| dense-300 | 0.9 | 300 | 1,200 |" in text
