"""``bench --dask`` on a process-based LocalCluster whose workers live in a folder of their
own and never see the client's files: a custom scenario (its own robot and scene, by
relative paths) and a Monte-Carlo world run there with the same rows as locally, each in
a process of its own; an unreachable scheduler, a worker with another usm-qp version and
a worker that dies mid-run each give one line, and nothing finished is lost."""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import sys
import threading
import time

import pytest

distributed = pytest.importorskip("distributed")
import cloudpickle  # noqa: E402  (installed with distributed)
import dask  # noqa: E402

from usm_qp.bench import cluster as bench_cluster  # noqa: E402
from usm_qp.bench import plan_monte_carlo, plan_scenario, run_bench  # noqa: E402
from usm_qp.bench.jobs import TIMING_KEYS  # noqa: E402
from usm_qp.cli import main  # noqa: E402
from usm_qp.errors import ClusterError  # noqa: E402
from usm_qp.paths import DEFAULT_ROBOT, TASKS_DIR  # noqa: E402

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import tests/

PILLAR = """<mujoco model="pillar">
  <include file="../models/my_usm.xml"/>
  <worldbody>
    <body name="obstacle_pillar" pos="4 0.6 0">
      <geom name="obstacle_pillar_0" type="cylinder" size="0.4 3" contype="0" conaffinity="1"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """Two single-threaded worker processes started in (and working from) their own folder;
    a task whose worker dies fails at once (no retry) so that the test can see it."""
    home = tmp_path_factory.mktemp("worker_home")
    here = os.getcwd()
    os.chdir(home)
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
            local = distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                             processes=True, dashboard_address=":0",
                                             local_directory=str(home))
    finally:
        os.chdir(here)
    with local:
        yield local


def _custom_scenario(folder):
    """A scenario that is not shipped: its robot and scene next to it, by relative paths."""
    (folder / "models").mkdir(parents=True)
    (folder / "scenes").mkdir()
    (folder / "cases").mkdir()
    shutil.copy(DEFAULT_ROBOT, folder / "models" / "my_usm.xml")
    (folder / "scenes" / "pillar.xml").write_text(PILLAR)
    text = (TASKS_DIR / "ca_single_tb.toml").read_text()
    text = text.replace('name = "ca_single_tb"', 'name = "pillar"\nrobot = "../models/my_usm.xml"')
    text = text.replace("../robots/scenes/single_cylinder.xml", "../scenes/pillar.xml")
    path = folder / "cases" / "pillar.toml"
    path.write_text(text)
    return path


def _outcome(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in TIMING_KEYS}


def test_rows_on_the_cluster_equal_local_rows(cluster, tmp_path):
    client_files = tmp_path / "client"
    planned = plan_scenario(_custom_scenario(client_files), backends=["daqp"], duration_s=3.0)
    jobs = [j for j in planned.jobs if (j.resolution, j.allocation) in
            (("srmtp", "pinv"), ("hqp", "qp"))]
    jobs += plan_monte_carlo(1, seed=7, methods=["hqp_whole_body"], duration_s=3.0).jobs
    shutil.rmtree(client_files)  # the workers (and the local runs) cannot read them now
    assert len(jobs) == 3
    remote = run_bench(jobs, dask=cluster.scheduler_address, stream=io.StringIO())
    local = run_bench(jobs, workers=2, stream=io.StringIO())
    assert [r["status"] for r in remote] == ["ok"] * 3, [r["status"] for r in remote]
    for a, b in zip(remote, local, strict=True):
        assert _outcome(a) == _outcome(b)  # metrics, thrust, track: the same runs
    assert remote[2]["method"] == "hqp_whole_body" and remote[0]["scenario"] == "pillar"
    with distributed.Client(cluster.scheduler_address) as client:
        worker_pids = set(client.run(os.getpid).values())
    pids = {r["pid"] for r in remote}
    assert len(pids) == 3 and not pids & worker_pids  # one fresh process per run


def _pretend_another_version():
    import usm_qp.bench.cluster as c

    real = c.package_versions

    def other():
        return real() | {"usm-qp": "0.0.0-other"}

    other.real = real
    c.package_versions = other


def _restore_version():
    import usm_qp.bench.cluster as c

    c.package_versions = getattr(c.package_versions, "real", c.package_versions)


def test_a_worker_with_another_version_is_refused(cluster, tmp_path, capsys):
    job = plan_scenario("station_keeping", backends=["daqp"], duration_s=0.3).jobs[0]
    out = tmp_path / "out"
    with distributed.Client(cluster.scheduler_address) as client:
        client.run(_pretend_another_version)
        try:
            with pytest.raises(ClusterError, match=r"usm-qp 0\.0\.0-other \(client \S+\)"):
                run_bench([job], dask=cluster.scheduler_address, stream=io.StringIO())
            code = main(["bench", "--dask", cluster.scheduler_address, "--scenario",
                         "station_keeping", "--duration", "0.3", "--out", str(out)])
        finally:
            client.run(_restore_version)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "0.0.0-other" in err and "worker" in err
    assert not out.exists()


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(bench_cluster, "CONNECT_TIMEOUT_S", 2.0)
    job = plan_scenario("station_keeping", backends=["daqp"], duration_s=0.3).jobs[0]
    start = time.perf_counter()
    with pytest.raises(ClusterError, match="cannot reach the scheduler"):
        run_bench([job], dask="tcp://127.0.0.1:9")
    assert time.perf_counter() - start < 15
    out = tmp_path / "out"
    code = main(["bench", "--dask", "tcp://127.0.0.1:9", "--scenario", "station_keeping",
                 "--duration", "0.3", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "tcp://127.0.0.1:9" in err
    assert not out.exists() and not (tmp_path / "out.partial.jsonl").exists()


def _kill_first_busy_worker(address: str, stop: threading.Event) -> list[int]:
    """SIGKILL the first worker seen running a task; return its pid (empty if none)."""
    with distributed.Client(address) as client:
        pids = client.run(os.getpid)
        while not stop.is_set():
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                os.kill(pids[busy[0]], signal.SIGKILL)
                return [pids[busy[0]]]
            time.sleep(0.02)
    return []


def test_a_worker_that_dies_mid_run_fails_its_rows_only(cluster, tmp_path, capsys):
    out = tmp_path / "out"
    done = threading.Event()
    killed: list[int] = []
    killer = threading.Thread(target=lambda: killed.extend(
        _kill_first_busy_worker(cluster.scheduler_address, done)))
    killer.start()
    try:
        code = main(["bench", "--dask", cluster.scheduler_address, "--scenario",
                     "station_keeping", "--scenario", "drift", "--scenario", "surge",
                     "--backend", "daqp", "--duration", "2", "--out", str(out)])
    finally:
        done.set()
        killer.join()
    assert killed and code == 0
    rows = json.loads((out / "bench.json").read_text())["rows"]
    failed = [r for r in rows if r["status"] != "ok"]
    assert len(rows) == 4 and 1 <= len(failed) < 4
    assert all(r["status"].startswith("failed: worker died (KilledWorker") for r in failed)
    assert all(r["status"] == "ok" and r["metrics"] for r in rows if r not in failed)
    said = [line for line in capsys.readouterr().err.splitlines()
            if line.startswith("usm-qp:")]  # the other lines are the progress display
    assert len(said) == 1 and f"{len(failed)} of 4 runs failed" in said[0]
    table = (out / "bench.md").read_text()
    assert table.count("failed: worker died") == len(failed)
    assert not (tmp_path / "out.partial.jsonl").exists()  # everything is in bench.json


def _run_processes() -> dict[int, int]:
    """pid -> parent pid of every ``python -m usm_qp.bench.child`` process (Linux /proc)."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                argv = f.read().split(b"\0")
            with open(f"/proc/{entry}/stat") as f:
                parent = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        if b"usm_qp.bench.child" in argv:
            found[int(entry)] = parent
    return found


def _kill_first_run_process(worker_pids: set[int], stop: threading.Event) -> list[int]:
    """SIGKILL the first run process seen under one of ``worker_pids``; return its pid."""
    while not stop.is_set():
        runs = [pid for pid, parent in _run_processes().items() if parent in worker_pids]
        if runs:
            os.kill(runs[0], signal.SIGKILL)
            return runs[:1]
        time.sleep(0.02)
    return []


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="finds the run processes in /proc")
def test_a_run_process_killed_mid_run_fails_its_row_only(cluster, tmp_path, capsys):
    """The process a worker starts for one run dies (SIGKILL): that row says so, the
    worker lives on and runs the others, and every finished row is kept."""
    with distributed.Client(cluster.scheduler_address) as client:
        client.wait_for_workers(2, timeout=60)  # a worker killed by another test is back
        worker_pids = set(client.run(os.getpid).values())
    out, done, killed = tmp_path / "out", threading.Event(), []
    killer = threading.Thread(target=lambda: killed.extend(
        _kill_first_run_process(worker_pids, done)))
    killer.start()
    try:
        code = main(["bench", "--dask", cluster.scheduler_address, "--scenario",
                     "station_keeping", "--backend", "daqp", "--duration", "2",
                     "--out", str(out)])
    finally:
        done.set()
        killer.join()
    assert killed and code == 0
    rows = json.loads((out / "bench.json").read_text())["rows"]
    failed = [r for r in rows if r["status"] != "ok"]
    assert len(rows) == 2 and len(failed) == 1
    assert failed[0]["status"] == "failed: the run's process died (killed by SIGKILL)"
    assert all(r["metrics"] for r in rows if r not in failed)
    with distributed.Client(cluster.scheduler_address) as client:
        assert set(client.run(os.getpid).values()) == worker_pids  # no worker died
    said = [line for line in capsys.readouterr().err.splitlines() if line.startswith("usm-qp:")]
    assert len(said) == 1 and "1 of 2 runs failed" in said[0]
    assert (out / "bench.md").read_text().count("failed: the run's process died") == 1
