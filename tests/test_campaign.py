"""``ltlmdp campaign``: spec expansion, resumable results, retries, the synth search as a campaign,
and a 2-worker Dask LocalCluster giving the same rows as the jobs run one after another."""

from __future__ import annotations

import json
import os

import pytest

from clirun import run_cli, without_times
from ltlmdp.campaign import RUN_FIELDS, Job, read_results
from ltlmdp.cli.campaign import expand_spec, run_campaign
from ltlmdp.errors import ParameterError

SPEC = "GF start & GF goal & G !trap"


def _spec(tmp_path, spec) -> str:
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec))
    return str(path)


def _answer(row: dict) -> dict:
    """A row without what describes the run (times, memory, worker)."""
    return without_times({k: v for k, v in row.items() if k not in RUN_FIELDS})


SMALL = {"jobs": [
    {"command": "learn", "model": "gridworld", "ltl": "GF A & GF B & G !C",
     "args": ["--episodes", "20", "--eval-every", "1000"], "seeds": [0, 1],
     "grid": {"--method": ["algorithm1", "q-rabin", "q-two-discount"]}, "name": "learners"},
    {"command": "check", "model": "example:grid5x5", "ltl": [SPEC, "GF goal"]},
    {"command": "synth", "model": "example:grid5x5", "ltl": SPEC, "args": ["--method", "vi"]},
]}


def test_expansion_is_the_cross_product_with_paths_from_the_spec_folder(tmp_path):
    spec = {"jobs": [{"command": "learn", "model": ["a.drn", "example:x", "gridworld:6", "/abs/b.drn"],
                      "ltl": ["GF a", "F b"], "seeds": [1, 2, 3], "grid": {"--method": ["q-rabin", "q-limit-reach"],
                                                                          "--lr": [0.1, 0.5]}}]}
    jobs = expand_spec(spec, str(tmp_path))
    assert len(jobs) == 4 * 2 * 3 * 2 * 2
    assert {j.model for j in jobs} == {str(tmp_path / "a.drn"), "example:x", "gridworld:6", "/abs/b.drn"}
    j = jobs[0]
    assert j.argv[:4] == ("learn", str(tmp_path / "a.drn"), "--ltl", "GF a")
    assert j.argv[-3:] == ("--seed", "1", "--json") and j.params == {"--method": "q-rabin", "--lr": "0.1"}
    assert len({x.key for x in jobs}) == len(jobs)
    assert Job(*[getattr(j, f) for f in ("command", "model", "ltl", "hoa", "argv")]).key == j.key


def test_synth_search_expands_into_its_schedule(tmp_path):
    from synth.rabin_reward import default_schedule

    jobs = expand_spec({"jobs": [{"command": "synth", "model": "m.drn", "ltl": "GF a", "search": True}]},
                       str(tmp_path))
    sched = default_schedule(500.0)
    assert [(float(j.params["--gamma"]), float(j.params["--w-bad"])) for j in jobs] == list(sched)
    assert all("--no-search" in j.argv for j in jobs)


@pytest.mark.parametrize("spec, msg", [
    ([], "jobs"), ({"jobs": []}, "empty"), ({"jobs": [1]}, "not an object"),
    ({"jobs": [{"command": "fly", "model": "m", "ltl": "GF a"}]}, "command"),
    ({"jobs": [{"command": "check", "ltl": "GF a"}]}, "model"),
    ({"jobs": [{"command": "check", "model": "m", "ltl": "GF a", "hoa": "a.hoa"}]}, "exactly one"),
    ({"jobs": [{"command": "check", "model": "m"}]}, "exactly one"),
    ({"jobs": [{"command": "check", "model": [], "ltl": "GF a"}]}, "model"),
    ({"jobs": [{"command": "check", "model": "m", "ltl": "GF a", "seeds": [1]}]}, "seeds"),
    ({"jobs": [{"command": "learn", "model": "m", "ltl": "GF a", "seeds": [-1]}]}, "seeds"),
    ({"jobs": [{"command": "learn", "model": "m", "ltl": "GF a", "args": "--x"}]}, "args"),
    ({"jobs": [{"command": "learn", "model": "m", "ltl": "GF a", "args": ["--json"]}]}, "--json"),
    ({"jobs": [{"command": "learn", "model": "m", "ltl": "GF a", "grid": {"lr": [1]}}]}, "option"),
    ({"jobs": [{"command": "learn", "model": "m", "ltl": "GF a", "grid": {"--lr": []}}]}, "no values"),
    ({"jobs": [{"command": "check", "model": "m", "ltl": "GF a", "search": True}]}, "search"),
    ({"jobs": [{"command": "check", "model": "m", "ltl": "GF a", "extra": 1}]}, "unknown key"),
    ({"jobs": [{"command": "check", "model": "m", "ltl": "GF a"},
               {"command": "check", "model": "m", "ltl": "GF a"}]}, "same"),
    ({"jobs": [{"command": "learn", "model": "m", "ltl": "GF a", "seeds": list(range(400)),
                "grid": {"--lr": list(range(300))}}]}, "more than"),
])
def test_bad_specs(tmp_path, spec, msg):
    with pytest.raises(ParameterError, match=msg):
        expand_spec(spec, str(tmp_path))


def test_sequential_campaign_records_retries_and_resumes(tmp_path):
    spec = {"jobs": [{"command": "check", "model": "example:grid5x5", "ltl": [SPEC, "GF zz"]}]}
    path = _spec(tmp_path, spec)
    out = tmp_path / "out"
    rc, stdout, err = run_cli(["campaign", path, "--out", str(out), "--sequential", "--json"])
    assert rc == 1, err  # a job failed (unknown label), after its retry
    summary = json.loads(stdout)
    assert (summary["jobs"], summary["ok"], summary["failed"], summary["retried"]) == (2, 1, 1, 1)
    lines = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    bad = [r for r in lines if r["ltl"] == "GF zz"]
    assert [r["attempt"] for r in bad] == [1, 2] and all(r["status"] == "failed" for r in bad)
    assert "zz" in bad[-1]["error"] and bad[-1]["exit_code"] == 2
    good = [r for r in lines if r["ltl"] == SPEC]
    assert len(good) == 1 and good[0]["status"] == "ok" and good[0]["result"]["pmax"] == 1.0
    # a rerun skips the job that is done, runs the failed one again; a cut-off line is ignored
    with open(out / "results.jsonl", "a") as fh:
        fh.write('{"key": "cut off')
    rc, stdout, _ = run_cli(["campaign", path, "--out", str(out), "--sequential", "--json"])
    again = json.loads(stdout)
    assert rc == 1 and (again["skipped"], again["ran"]) == (1, 1)
    rows = read_results(str(out / "results.jsonl"))
    assert len(rows) == 2 and sum(r["status"] == "ok" for r in rows.values()) == 1


def test_a_killed_job_is_recorded_and_retried_once(tmp_path):
    spec = {"jobs": [{"command": "learn", "model": "gridworld:40", "ltl": "GF A & GF B & G !C",
                      "args": ["--episodes", "100000"], "seeds": [0]}]}
    out = tmp_path / "out"
    rc, stdout, err = run_cli(["campaign", _spec(tmp_path, spec), "--out", str(out), "--sequential",
                               "--isolate", "--timeout", "0.5", "--json"])
    assert rc == 1, err
    lines = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert [r["attempt"] for r in lines] == [1, 2]
    assert all(r["status"] == "failed" and "killed after the 0.5 s time limit" in r["error"]
               for r in lines)
    assert all(r["peak_rss_mb"] and r["peak_rss_mb"] > 10 for r in lines)


def test_the_synth_search_as_a_campaign_gives_synth_own_steps(tmp_path):
    """Every step of synth's search, run as its own job, certifies what synth's search found
    at that step (synth stops at the first step that attains Pmax)."""
    model = "example:grid5x5"
    rc, out, err = run_cli(["synth", model, "--ltl", "GF start & GF goal", "--json"])
    assert rc == 0, err
    own = json.loads(out)["search"]
    spec = {"jobs": [{"command": "synth", "model": model, "ltl": "GF start & GF goal", "search": True}]}
    summary = run_campaign(expand_spec(spec, str(tmp_path)), str(tmp_path), sequential=True)
    assert summary["all_ok"]
    rows = read_results(str(tmp_path / "results.jsonl"))
    by_step = {(r["result"]["gamma"], r["result"]["w_bad"]): r["result"] for r in rows.values()}
    assert len(by_step) == summary["jobs"] == 16
    for step in own[1:]:  # the first step of synth's search is --gamma / --w-bad, not the schedule's
        got = by_step[(step["gamma"], step["w_bad"])]
        assert got["certified_probability"] == step["certified_probability"]
        assert got["probability_one"] == step["probability_one"]


def test_localcluster_gives_the_rows_of_the_sequential_run(tmp_path):
    pytest.importorskip("dask")
    pytest.importorskip("distributed")
    path = _spec(tmp_path, SMALL)
    seq, par = tmp_path / "seq", tmp_path / "par"
    rc, out, err = run_cli(["campaign", path, "--out", str(seq), "--sequential", "--json"])
    assert rc == 0, err
    rc, out, err = run_cli(["campaign", path, "--out", str(par), "--workers", "2", "--json"])
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["engine"] == "LocalCluster" and summary["workers"] == 2 and summary["ok"] == 9
    a = read_results(str(seq / "results.jsonl"))
    b = read_results(str(par / "results.jsonl"))
    assert set(a) == set(b) and len(a) == 9
    for key in a:
        assert _answer(a[key]) == _answer(b[key]), a[key]["argv"]
    assert len({r["worker"] for r in b.values()}) == 2  # both workers ran jobs
    if summary["parquet"]:
        pq = pytest.importorskip("pyarrow.parquet")
        t = pq.read_table(summary["parquet"])
        assert t.num_rows == 9 and "result.pmax" in t.column_names
    # a rerun on the cluster has nothing to do
    rc, out, _ = run_cli(["campaign", path, "--out", str(par), "--workers", "2", "--json"])
    assert rc == 0 and json.loads(out)["skipped"] == 9


def test_campaign_options(tmp_path):
    path = _spec(tmp_path, SMALL)
    for extra, msg in [(["--timeout", "1"], "--isolate"), (["--scheduler", "tcp://x:1", "--workers", "2"], "--workers"),
                       (["--workers", "0"], "--workers")]:
        rc, out, err = run_cli(["campaign", path, "--out", str(tmp_path / "o"), *extra])
        assert rc == 2 and out == "" and msg in err, err
    assert not os.path.exists(tmp_path / "o")


# ---------------------------------------------------------------- the engine on its own
def _toy_call(argv):
    """A front end of the test's own: ``toy N`` gives {"n": N}; ``toy fail`` fails, ``toy flaky``
    fails on its first run in this process."""
    from ltlmdp.campaign import JobOutcome

    what = argv[1]
    if what == "fail":
        return JobOutcome(2, None, "toy: failed on purpose")
    if what == "flaky":
        _FLAKY.append(1)
        if len(_FLAKY) == 1:
            return JobOutcome(2, None, "toy: first attempt fails")
    return JobOutcome(0, {"n": what})


_FLAKY: list = []


def _toy_runner():
    from ltlmdp.campaign import JobRunner

    return JobRunner(call=_toy_call, process=lambda argv: ["false"], read=lambda *a: None)


def test_the_engine_runs_any_front_end(tmp_path):
    """ltlmdp.campaign knows command lines and rows, not the commands: a runner of this test's
    own gets the same rows, retries and resumption."""
    from ltlmdp.campaign import Job, run_campaign as engine_run

    _FLAKY.clear()
    jobs = [Job("check", "m", "GF a", None, ("toy", x, "--json")) for x in ("1", "fail", "flaky")]
    summary = engine_run(jobs, str(tmp_path), _toy_runner(), sequential=True)
    assert (summary["ok"], summary["failed"], summary["retried"]) == (2, 1, 2)
    rows = read_results(str(tmp_path / "results.jsonl"))
    by = {r["argv"][1]: r for r in rows.values()}
    assert by["1"]["result"] == {"n": "1"} and by["1"]["attempt"] == 1
    assert by["fail"]["status"] == "failed" and by["fail"]["error"] == "toy: failed on purpose"
    assert by["flaky"]["status"] == "ok" and by["flaky"]["attempt"] == 2
    again = engine_run(jobs, str(tmp_path), _toy_runner(), sequential=True)
    assert (again["skipped"], again["ran"]) == (2, 1)


def test_jobs_in_threads_need_no_lock_and_share_no_peak(tmp_path):
    """Two in-process jobs at once in one process: the same rows as one after another (the
    commands share no state), and no peak memory or CPU time for either (the process's
    figures are not a job's own then)."""
    import threading

    from ltlmdp.campaign import run_job
    from ltlmdp.cli.campaign import RUNNER

    jobs = [j.inputs() for j in expand_spec(SMALL, str(tmp_path))][:2]
    alone = [run_job(j, RUNNER) for j in jobs]
    assert all(r["status"] == "ok" and r["peak_rss_mb"] and r["cpu"] is not None for r in alone)
    rows: list = [None, None]
    gate = threading.Barrier(2)

    def one(i):
        gate.wait()
        rows[i] = run_job(jobs[i], RUNNER)

    threads = [threading.Thread(target=one, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(alone, rows):
        assert _answer(a) == _answer(b)
    overlapped = [r for r in rows if r["peak_rss_mb"] is None]
    assert all(r["cpu"] is None for r in overlapped)
    assert overlapped, "the two jobs did not overlap"  # (each is ~0.1 s, started together)


def test_an_in_process_job_calls_compute_and_prints_nothing(capsys):
    from ltlmdp.cli import build_parser
    from ltlmdp.cli.campaign import run_in_process
    from ltlmdp.cli.check import compute

    argv = ["check", "example:grid5x5", "--ltl", SPEC, "--json"]
    got = run_in_process(argv)
    out, err = capsys.readouterr()
    assert out == "" and err == ""
    assert got.ok and got.exit_code == 0
    assert without_times(got.result) == without_times(compute(build_parser().parse_args(argv)))
    bad = run_in_process(["check", "example:grid5x5", "--ltl", "GF zz", "--json"])
    assert (bad.exit_code, bad.result) == (2, None) and "zz" in bad.error
    typo = run_in_process(["check", "example:grid5x5", "--ltl", SPEC, "--bogus", "--json"])
    assert typo.exit_code == 2 and "unrecognized arguments: --bogus" in typo.error


def test_a_learn_row_reports_the_exact_discounted_return_beside_the_certified_probability(tmp_path):
    """Each learn job's row carries the learned policy's certified satisfaction probability
    and, beside it, its exact discounted return (value within its bounds, the learner's
    reward and discount), the same as ``ltlmdp learn ... --json`` run alone."""
    spec = {"jobs": [{"command": "learn", "model": "example:grid5x5", "ltl": SPEC,
                      "args": ["--episodes", "60"], "seeds": [3],
                      "grid": {"--method": ["algorithm1", "q-two-discount"]}}]}
    summary = run_campaign(expand_spec(spec, str(tmp_path)), str(tmp_path), sequential=True)
    assert summary["ok"] == 2, summary
    rows = read_results(str(tmp_path / "results.jsonl"))
    for row in rows.values():
        learned = row["result"]["learned"]
        assert 0.0 <= learned["certified_probability"] <= 1.0
        ret = learned["discounted_return"]
        assert ret is not None and isinstance(ret["gamma"], float) and ret["reward"]
        lo, hi = ret["bounds"]
        assert lo <= ret["value"] <= hi and hi - lo <= 1e-6 * max(1.0, abs(ret["value"]))
        rc, out, err = run_cli(list(row["argv"]))
        assert rc in (0, 1), err
        alone = json.loads(out)["learned"]
        assert alone["discounted_return"] == ret
        assert alone["certified_probability"] == learned["certified_probability"]
