"""Peak memory of ``usm-qp run SCENARIO`` with and without ``--video`` (docs/reliability.md).

    .venv/bin/python benchmarks/video_memory.py [--scenario pf_spiral_3d] [--duration S]
        [--repeat 1]

Runs the two commands one after the other, each in a fresh process, and reports for each

* ``peak_rss_mb`` of its metrics.json: the usm-qp process's own peak resident memory
  (``getrusage``) when the metrics are computed, right after the simulation;
* the process's peak over its whole life (``ru_maxrss`` of the finished child from
  ``wait4``, what ``/usr/bin/time -v`` reports), plots included;
* the peak of the process tree's summed proportional set size (PSS: shared pages
  divided among the processes sharing them), sampled every 20 ms from /proc: usm-qp
  plus the ffmpeg encoder it streams the frames to (and any short-lived child, such as
  ``git`` asked for the commit, whose copy-on-write pages RSS would count twice).

The video's frames stream to ffmpeg as they are rendered, so the difference is the
renderer's fixed cost (an OpenGL context, in Mesa's software rasteriser on a machine
without a GPU) and ffmpeg's, not a cost per frame.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SAMPLE_S = 0.02


def _pss_mb(pid: int) -> float:
    """Proportional set size [MB]: resident memory with shared pages split among the
    processes sharing them (a forked child's copy-on-write pages are not counted twice)."""
    try:
        with open(f"/proc/{pid}/smaps_rollup") as rollup:
            for line in rollup:
                if line.startswith("Pss:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def _tree(pid: int) -> list[int]:
    """``pid`` and its descendants (from /proc/*/stat parent ids)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as stat:
                    parent = int(stat.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(parent, []).append(int(entry))
    tree, todo = [], [pid]
    while todo:
        p = todo.pop()
        tree.append(p)
        todo += children.get(p, [])
    return tree


def measure(command: list[str]) -> dict:
    """Run ``command``; its peaks (see the module docstring) and wall time."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               env=env)
    tree_peak, start = 0.0, time.perf_counter()
    while True:
        pid, status, usage = os.wait4(process.pid, os.WNOHANG)
        if pid:
            break
        tree_peak = max(tree_peak, sum(_pss_mb(p) for p in _tree(process.pid)))
        time.sleep(SAMPLE_S)
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed: {process.stderr.read()[-500:]}")
    return {"wall_s": time.perf_counter() - start, "tree_peak_mb": tree_peak,
            "process_peak_mb": usage.ru_maxrss / 1024}


def run(scenario: str, video: bool, out: Path, duration: float | None = None) -> dict:
    """One measured ``usm-qp run`` into ``out`` (``duration``: simulate at most that)."""
    command = [sys.executable, "-m", "usm_qp.cli", "run", scenario, "--out", str(out)]
    if duration is not None:
        command += ["--set", f"duration_s={duration:g}"]
    result = measure(command + (["--video"] if video else []))
    metrics = json.loads((out / "metrics.json").read_text())
    return result | {"video": video, "metrics_peak_rss_mb": metrics["peak_rss_mb"],
                     "simulated_s": metrics["duration_s"],
                     "frames": _frames(out / "video.mp4") if video else 0}


def _frames(path: Path) -> int:
    import imageio_ffmpeg

    return imageio_ffmpeg.count_frames_and_secs(str(path))[0]


def main() -> None:
    """Measure both runs and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="pf_spiral_3d")
    parser.add_argument("--duration", type=float, help="simulated seconds (default: the "
                        "scenario's own)")
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            for video in (False, True):
                rows.append(run(args.scenario, video, Path(tmp) / f"{i}-{video}",
                                args.duration))
    limit = "" if args.duration is None else f" --set duration_s={args.duration:g}"
    print(f"usm-qp run {args.scenario}{limit} [--video], {args.repeat} run(s) each, one "
          "process each")
    print("| run | simulated [s] | frames | metrics peak_rss_mb | process peak [MB] | "
          "process tree peak, PSS [MB] | wall [s] |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {'--video' if r['video'] else 'no video'} | {r['simulated_s']:.1f} | "
              f"{r['frames']} | {r['metrics_peak_rss_mb']:.0f} | {r['process_peak_mb']:.0f} | "
              f"{r['tree_peak_mb']:.0f} | {r['wall_s']:.0f} |")
    base = [r for r in rows if not r["video"]]
    with_video = [r for r in rows if r["video"]]
    for key in ("metrics_peak_rss_mb", "process_peak_mb", "tree_peak_mb"):
        diff = max(v[key] for v in with_video) - min(b[key] for b in base)
        print(f"{key}: --video adds at most {diff:.0f} MB")


if __name__ == "__main__":
    main()
