"""``usm-qp bench``: the plan covers every back-end, rows come back in order from the
local pool and from a Dask cluster alike, and the outputs are written."""

from __future__ import annotations

import io
import json

import pytest

from usm_qp.bench import BenchJob, bench_markdown, plan, run_bench, write_bench
from usm_qp.cli import main
from usm_qp.errors import UsmQpError
from usm_qp.solvers import available_solvers

TINY = [BenchJob("station_keeping", "-", "pinv", "-", 0.3),
        BenchJob("station_keeping", "-", "qp", "daqp", 0.3)]


def test_quick_plan_has_every_backend_for_the_hqp_and_both_allocations():
    jobs = plan(quick=True)
    hqp = {(j.backend, j.allocation) for j in jobs if j.resolution == "hqp"}
    backends = available_solvers()
    assert len(backends) >= 6
    assert hqp == {(b, a) for b in backends for a in ("pinv", "qp")}
    assert {j.resolution for j in jobs} == {"srmtp", "hqp", "weighted", "-"}


def test_plan_filters_and_rejects_unknown_scenarios():
    with pytest.raises(UsmQpError, match="unknown scenario 'nope'"):
        plan(quick=True, scenarios=["nope"])
    jobs = plan(quick=False, scenarios=["ca_single_tb"], backends=["daqp"],
                resolutions=["srmtp", "hqp"], allocations=["qp"])
    assert [(j.resolution, j.backend, j.allocation) for j in jobs] == [
        ("srmtp", "daqp", "qp"), ("hqp", "daqp", "qp")]


def test_pool_rows_in_job_order_with_plain_progress_lines(tmp_path):
    stream = io.StringIO()  # not a terminal: one plain line per finished run
    rows = run_bench(TINY, workers=2, stream=stream)
    assert [(r["allocation"], r["backend"]) for r in rows] == [("pinv", "-"), ("qp", "daqp")]
    assert all(r["status"] == "ok" and r["duration_s"] == pytest.approx(0.3) for r in rows)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2 and all(line.startswith(("[1/2]", "[2/2]")) for line in lines)
    paths = write_bench(rows, tmp_path / "out", "test")
    assert {p.name for p in paths} == {"bench.json", "bench.md",
                                      "comparison_station_keeping.png"}
    data = json.loads((tmp_path / "out" / "bench.json").read_text())
    assert len(data["rows"]) == 2 and "track" not in data["rows"][0]
    assert bench_markdown(rows, "test").count("| station_keeping |") == 2


def test_dask_cluster_gives_the_same_rows():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        rows = run_bench(TINY[:1], dask=cluster.scheduler_address, stream=io.StringIO())
    local = run_bench(TINY[:1], workers=1, stream=io.StringIO())
    assert rows[0]["status"] == local[0]["status"] == "ok"
    for key in ("thrust_integral", "duration_s"):
        assert rows[0][key] == local[0][key]  # deterministic: same run, same figures


def test_bench_cli_bad_input_is_one_line(tmp_path, capsys):
    code = main(["bench", "--scenario", "nope", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "unknown scenario" in err
    code = main(["bench", "--workers", "0", "--scenario", "station_keeping",
                 "--out", str(tmp_path / "b")])
    assert code == 2 and "--workers" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()
