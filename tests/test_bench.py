"""``usm-qp bench``: the plan comes from what each scenario's controller uses (not its file
name), the combinations it leaves out really cannot differ, every run is a process of its
own whose death fails only its row, rows come back in job order with progress lines and
a journal, and bad input is one line."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from usm_qp.bench import (
    BenchJob,
    bench_markdown,
    plan,
    plan_scenario,
    run_bench,
    run_job,
    write_bench,
)
from usm_qp.cli import main
from usm_qp.errors import ParameterError, SolverNotFound, UsmQpError
from usm_qp.paths import TASKS_DIR
from usm_qp.solvers import available_solvers

OUTCOME = ("status", "duration_s", "thrust_integral", "saturation_fraction", "metrics", "track")


def _triples(jobs) -> set[tuple[str, str, str]]:
    return {(j.resolution, j.allocation, j.backend) for j in jobs}


def _job(name: str, resolution="-", allocation="-", backend="-", duration=1.0) -> BenchJob:
    """A job built by hand, whatever the planner would keep."""
    bundle = plan_scenario(name).jobs[0].bundle
    return BenchJob(name, resolution, allocation, backend, bundle, duration)


def test_quick_plan_keeps_every_backend_where_a_qp_is_reached():
    backends = available_solvers()
    assert len(backends) >= 6
    jobs = plan(quick=True)
    ca = [j for j in jobs if j.scenario == "ca_single_tb" and j.resolution == "hqp"]
    assert _triples(ca) == {("hqp", a, b) for b in backends for a in ("pinv", "qp")}
    pf = [j for j in jobs if j.scenario == "pf_waypoints_cc_on" and j.resolution == "hqp"]
    assert _triples(pf) == {("hqp", "pinv", "-"), ("hqp", "qp", "daqp")}  # no QP but the
    # allocation's: one back-end
    assert {j.resolution for j in jobs} == {"srmtp", "hqp", "weighted", "-"}
    assert all(j.duration_s is not None for j in jobs)


def test_plan_reads_the_kind_from_the_scenario_not_its_file_name(tmp_path):
    keeping = (TASKS_DIR / "station_keeping.toml").read_text()
    fake = tmp_path / "ca_fake.toml"  # a name that used to mean "collision avoidance"
    fake.write_text(keeping.replace('name = "station_keeping"', 'name = "ca_fake"'))
    planned = plan_scenario(fake, backends=["daqp", "osqp"])
    assert planned.name == "ca_fake" and not planned.use.has_stack
    assert _triples(planned.jobs) == {("-", "pinv", "-"), ("-", "qp", "daqp")}
    assert _triples(plan_scenario(fake, backends=["osqp"]).jobs) == {
        ("-", "pinv", "-"), ("-", "qp", "osqp")}  # the first one named, without daqp
    path_text = (TASKS_DIR / "pf_waypoints_cc_on.toml").read_text()
    other = tmp_path / "my_case.toml"
    other.write_text(path_text)
    assert (_triples(plan_scenario(other).jobs)
            == _triples(plan_scenario("pf_waypoints_cc_on").jobs))
    off = tmp_path / "pf_named_like_a_stack.toml"
    off.write_text(path_text.replace("enabled = true", "enabled = false"))
    assert not plan_scenario(off).use.has_stack


def _outcome(row: dict) -> dict:
    assert row["status"] == "ok", row["status"]
    return {k: row[k] for k in OUTCOME}


@pytest.mark.parametrize(("name", "variants"), [
    # the HQP on a stack of equality tasks never calls its back-end
    ("pf_waypoints_cc_on", [("hqp", "pinv", b) for b in ("-", "daqp", "quadprog", "osqp")]),
    # without the configuration controller the resolution is never called
    ("pf_waypoints_cc_off", [("-", "pinv", "-"), ("srmtp", "pinv", "-"), ("hqp", "pinv", "-"),
                             ("weighted", "pinv", "daqp")]),
    # an open-loop run neither allocates nor resolves
    ("drift", [("-", "-", "-"), ("hqp", "qp", "daqp"), ("weighted", "pinv", "osqp")]),
])
def test_left_out_combinations_give_identical_runs(name, variants):
    kept = _triples(plan_scenario(name).jobs)
    assert sum(v in kept for v in variants) == 1  # the planner keeps exactly one of them
    rows = [run_job(_job(name, *v, duration=2.0)) for v in variants]
    first = _outcome(rows[0])
    for row in rows[1:]:
        assert _outcome(row) == first


def test_the_allocation_backend_alone_changes_a_run_only_within_its_tolerance(monkeypatch):
    """Where the allocation's QP is the run's only QP the planner keeps one back-end: the
    others give the same run to their tolerance (the allocation QP's answer is unique),
    on a run whose allocations do reach the QP; the pinv allocation, kept, differs."""
    from usm_qp.control import saturated_qp

    calls: dict[str, int] = {}
    real = saturated_qp.solve_qp

    def counting(*args, solver, **kwargs):
        calls[solver] = calls.get(solver, 0) + 1
        return real(*args, solver=solver, **kwargs)

    monkeypatch.setattr(saturated_qp, "solve_qp", counting)
    name = "pf_waypoints_cc_on"
    kept = _triples(plan_scenario(name).jobs)
    variants = [("srmtp", "qp", b) for b in ("daqp", "quadprog", "osqp", "clarabel")]
    assert [v in kept for v in variants] == [True, False, False, False]
    rows = [run_job(_job(name, *v, duration=10.0)) for v in variants]
    assert all(calls.get(b, 0) >= 50 for _, _, b in variants), calls  # the QP is reached
    first = _outcome(rows[0])
    for row in rows[1:]:
        other = _outcome(row)
        assert np.allclose(other["track"], first["track"], rtol=0.0, atol=1e-6)
        assert other["thrust_integral"] == pytest.approx(first["thrust_integral"], rel=1e-6)
        numbers = {k for k, v in first["metrics"].items() if isinstance(v, float)}
        assert numbers and {k: v for k, v in other["metrics"].items() if k not in numbers} \
            == {k: v for k, v in first["metrics"].items() if k not in numbers}
        for key in numbers:
            assert other["metrics"][key] == pytest.approx(first["metrics"][key], rel=1e-6,
                                                          abs=1e-9), key
    pinv = _outcome(run_job(_job(name, "srmtp", "pinv", "-", duration=10.0)))
    assert not np.allclose(pinv["track"], first["track"], rtol=0.0, atol=1e-3)


def test_the_weighted_qp_backend_on_equality_tasks_changes_a_run_only_within_tolerance(
        monkeypatch):
    """On a stack of equality tasks only the weighted QP is unconstrained with one optimum:
    with the pinv allocation (no other QP) the planner keeps one back-end, and the others,
    each solving every tick's QP, give the same run to their tolerance."""
    from usm_qp.resolutions.recovery import LevelSolver

    calls: dict[str, int] = {}
    real = LevelSolver.solve

    def counting(self, *args, **kwargs):
        calls[self.solver] = calls.get(self.solver, 0) + 1
        return real(self, *args, **kwargs)

    monkeypatch.setattr(LevelSolver, "solve", counting)
    name = "pf_waypoints_cc_on"
    kept = _triples(plan_scenario(name).jobs)
    variants = [("weighted", "pinv", b) for b in ("daqp", "osqp", "clarabel")]
    assert [v in kept for v in variants] == [True, False, False]
    assert {("weighted", "qp", b) for b in available_solvers()} <= kept
    rows = [run_job(_job(name, *v, duration=5.0)) for v in variants]
    assert all(calls.get(b, 0) >= 400 for _, _, b in variants), calls  # a QP every tick
    first = _outcome(rows[0])
    for row in rows[1:]:
        other = _outcome(row)
        assert np.allclose(other["track"], first["track"], rtol=0.0, atol=1e-5)
        assert other["thrust_integral"] == pytest.approx(first["thrust_integral"], rel=1e-6)
        assert other["metrics"]["path_deviation_integral"] == pytest.approx(
            first["metrics"]["path_deviation_integral"], rel=1e-6)


def test_a_kept_combination_does_differ():
    """The control for the test above: runs the planner keeps apart are not the same."""
    hqp, weighted = (run_job(_job("pf_waypoints_cc_on", r, "pinv", b, duration=2.0))
                     for r, b in (("hqp", "-"), ("weighted", "daqp")))
    assert _outcome(hqp)["track"] != _outcome(weighted)["track"]


def test_pool_rows_in_job_order_with_progress_lines_and_a_journal(tmp_path):
    jobs = [_job("station_keeping", "-", "pinv", "-", 0.3),
            _job("station_keeping", "-", "qp", "daqp", 0.3)]
    stream = io.StringIO()  # not a terminal: one plain line per finished run
    rows = run_bench(jobs, workers=2, stream=stream, journal=tmp_path / "j.jsonl")
    assert [(r["allocation"], r["backend"]) for r in rows] == [("pinv", "-"), ("qp", "daqp")]
    assert all(r["status"] == "ok" and r["duration_s"] == pytest.approx(0.3) for r in rows)
    assert len({r["pid"] for r in rows} | {os.getpid()}) == 3  # a process per run
    lines = stream.getvalue().splitlines()
    assert sorted(line[:5] for line in lines) == ["[1/2]", "[2/2]"]
    journal = [json.loads(line) for line in (tmp_path / "j.jsonl").read_text().splitlines()]
    assert sorted(r["pid"] for r in journal) == sorted(r["pid"] for r in rows)
    paths = write_bench(rows, tmp_path / "out", "test")
    assert {p.name for p in paths} == {"bench.json", "bench.md", "overview.png",
                                      "comparison_station_keeping.png"}
    data = json.loads((tmp_path / "out" / "bench.json").read_text())
    assert len(data["rows"]) == 2 and "track" not in data["rows"][0]
    assert bench_markdown(rows, "test").count("| station_keeping |") == 2


class _DiesWhenUnpickled:
    """A stand-in bundle: unpickling it ends the process at once (exit status 9)."""

    def __reduce__(self):
        return (os._exit, (9,))


def test_a_run_whose_process_dies_fails_only_its_own_row():
    good = _job("station_keeping", "-", "pinv", "-", 0.3)
    doomed = BenchJob("doomed", "-", "pinv", "-", _DiesWhenUnpickled(), 0.3)
    rows = run_bench([doomed, good], workers=1, stream=io.StringIO())
    assert rows[0]["scenario"] == "doomed"
    assert rows[0]["status"] == "failed: the run's process died (exit code 9)"
    assert rows[1]["status"] == "ok"
    assert "failed: the run's process died" in bench_markdown(rows, "test")


def test_run_bench_bad_arguments_raise_usm_qp_errors():
    job = _job("station_keeping", "-", "pinv", "-", 0.3)
    with pytest.raises(ParameterError, match="workers must be >= 1, got 0"):
        run_bench([job], workers=0)
    with pytest.raises(ParameterError, match="workers must be an integer"):
        run_bench([job], workers=1.5)
    with pytest.raises(ParameterError, match="jobs is empty"):
        run_bench([])
    with pytest.raises(ParameterError, match="BenchJob"):
        run_bench(["station_keeping"])


def test_plan_filters_and_rejects_unknown_names():
    with pytest.raises(UsmQpError, match="unknown scenario 'nope'"):
        plan(quick=True, scenarios=["nope"])
    with pytest.raises(SolverNotFound, match="nosuch"):
        plan(scenarios=["station_keeping"], backends=["nosuch"])
    with pytest.raises(ParameterError, match="resolution 'fast'"):
        plan(scenarios=["station_keeping"], resolutions=["fast"])
    jobs = plan(scenarios=["ca_single_tb"], backends=["daqp"], resolutions=["srmtp", "hqp"],
                allocations=["qp"])
    assert [(j.resolution, j.backend, j.allocation) for j in jobs] == [
        ("srmtp", "daqp", "qp"), ("hqp", "daqp", "qp")]
    # a filter never removes what a run does not use: drift has no resolution to filter
    assert _triples(plan(scenarios=["drift"], resolutions=["hqp"], allocations=["qp"])) == {
        ("-", "-", "-")}


def test_bench_plan_flag_prints_the_plan(capsys):
    assert main(["bench", "--plan", "--scenario", "drift", "--scenario", "ca_single_tb"]) == 0
    out = capsys.readouterr().out
    total = len(plan(scenarios=["drift", "ca_single_tb"]))
    assert f"**{total}**" in out and "| drift | open loop | - | 1 |" in out


def test_bench_cli_bad_input_is_one_line(tmp_path, capsys):
    out = tmp_path / "b"
    code = main(["bench", "--scenario", "nope", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "unknown scenario" in err
    assert main(["bench", "--scenario", "drift", "--backend", "nosuch", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nosuch" in err
    with pytest.raises(SystemExit) as info:
        main(["bench", "--workers", "0", "--scenario", "station_keeping", "--out", str(out)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1 and "--workers" in err
    assert not out.exists()


def test_an_interrupted_bench_keeps_its_finished_rows(tmp_path):
    """SIGINT (or a batch system's SIGTERM) mid-bench: the run in flight ends at once,
    the finished rows stay in the journal, no half-written output folder."""
    out, journal = tmp_path / "b", tmp_path / "b.partial.jsonl"
    bench = subprocess.Popen(
        [sys.executable, "-m", "usm_qp.cli", "bench", "--scenario", "station_keeping",
         "--backend", "daqp", "--backend", "osqp", "--duration", "120", "--workers", "1",
         "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not (journal.is_file() and journal.read_text().count("\n") >= 1):
        assert bench.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    bench.send_signal(signal.SIGINT)
    sent = time.monotonic()
    _, err = bench.communicate(timeout=60)
    assert bench.returncode == 130 and time.monotonic() - sent < 10
    assert err.splitlines()[-1] == f"usm-qp: interrupted; the finished runs are in {journal}"
    rows = [json.loads(line) for line in journal.read_text().splitlines()]
    assert len(rows) == 1 and rows[0]["status"] == "ok" and rows[0]["duration_s"] == 120
    assert not out.exists()


def test_python_bad_input_names_the_argument():
    with pytest.raises(ParameterError, match="duration_s must be > 0"):
        plan(scenarios="drift", duration_s=-1.0)
    with pytest.raises(ParameterError, match="backends must be a name or a list"):
        plan(scenarios="drift", backends=3)
    assert _triples(plan(scenarios="station_keeping", backends="daqp")) == {
        ("-", "pinv", "-"), ("-", "qp", "daqp")}  # one name is a list of one
    from usm_qp.bench import plan_monte_carlo

    with pytest.raises(ParameterError, match=r"plan_monte_carlo: n \(worlds\) must be >= 1"):
        plan_monte_carlo(0)
    with pytest.raises(ParameterError, match="plan_monte_carlo: method 'fast' is not one of"):
        plan_monte_carlo(1, methods=["fast"])


def test_monte_carlo_jobs_carry_their_worlds(tmp_path):
    from usm_qp.bench import plan_monte_carlo, write_monte_carlo
    from usm_qp.scenarios.worlds import obstacle_field

    mc = plan_monte_carlo(2, seed=11, methods=["srmtp_tasks", "hqp_caps"], duration_s=1.0)
    assert list(mc.worlds) == ["field_11.xml", "field_12.xml"]
    assert [(j.method, j.sets[0]) for j in mc.jobs] == [
        (m, f'avoidance.scene="worlds/field_{s}.xml"') for s in (11, 12)
        for m in ("srmtp_tasks", "hqp_caps")]
    for job in mc.jobs:
        seed = int(job.sets[0].split("_")[-1].split(".")[0])
        carried = [c for name, c, _ in job.bundle.files if name.endswith(f"field_{seed}.xml")]
        assert len(carried) == 1
        # the world's own text, with the absolute include of the robot made portable
        assert carried[0].decode().split("<worldbody>")[1] == \
            obstacle_field(seed).split("<worldbody>")[1]
    rows = [{**j.row(), "status": "failed: test"} for j in mc.jobs]
    names = {p.name for p in write_monte_carlo(rows, tmp_path / "mc", "test", mc.worlds)}
    assert names == {"bench.json", "bench.md", "monte_carlo.json", "monte_carlo.md", "worlds"}
    assert (tmp_path / "mc" / "worlds" / "field_12.xml").read_text() == mc.worlds["field_12.xml"]


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_a_bar_on_a_terminal_and_lines_otherwise():
    from usm_qp.bench.progress import Progress

    jobs = [BenchJob("a", "-", "pinv", "-", None, simulated_s=30.0),
            BenchJob("b", "hqp", "qp", "daqp", None, simulated_s=10.0)]
    rows = [{"status": "ok", "wall_s": 1.0}, {"status": "failed: x", "wall_s": 2.0}]
    for stream in (_Terminal(), io.StringIO()):
        progress = Progress(jobs, stream)
        for job, row in zip(jobs, rows, strict=True):
            progress.update(job, row)
        progress.close()
        text = stream.getvalue()
        if isinstance(stream, _Terminal):  # tqdm redraws one line: runs done/total, ETA
            assert "2/2 runs" in text and "100%" in text and "<" in text
            assert text.count("\n") <= 1
        else:
            lines = text.splitlines()
            assert lines[0].startswith("[1/2] a -/- alloc=pinv: ok (1.0 s, eta ")
            assert lines[1] == "[2/2] b hqp/daqp alloc=qp: failed: x (2.0 s)"
    # the ETA weighs runs by simulated time: 30 of 40 s done -> a third of the elapsed left
    progress = Progress(jobs, io.StringIO())
    progress.update(jobs[0], rows[0])
    elapsed = time.perf_counter() - progress.start
    assert progress.eta_s() == pytest.approx(elapsed / 3, rel=0.2, abs=0.05)


def test_every_shipped_scenario_has_a_headline_metric_in_its_rows():
    """The overview colours each scenario by a metric of its own kind (not the controller's
    tick): every shipped scenario's row carries one of the headline metrics, a number."""
    from usm_qp.bench.figures import HEADLINES, TIMING_HEADLINE, headline
    from usm_qp.scenarios.catalog import shipped_scenarios

    names = {h[0] for h in HEADLINES}
    kinds = {}
    for shipped in shipped_scenarios():
        row = run_job(plan_scenario(shipped.name, backends=["daqp"], duration_s=0.2).jobs[0])
        metric, _, _ = headline([row], shipped.name)
        assert metric != TIMING_HEADLINE[0] and metric in names, shipped.name
        assert np.isfinite(row["metrics"][metric]), shipped.name
        kinds[shipped.name] = metric
    assert kinds["drift"] == "depth_drift_m" and kinds["surge"] == "final_surge_speed_mps"

