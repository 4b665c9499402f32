"""Result folders (docs/reliability.md, "Result folders"): the modes a folder gets under
a few umasks, and what a reader in another process sees while a folder is replaced over
and over, with the atomic exchange and with the rename-aside fallback.

    .venv/bin/python benchmarks/result_folders.py [--replacements 2000]
"""

from __future__ import annotations

import argparse
import os
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from usm_qp.scenarios.folders import exchange, replacing_folder

READER = """
import os, sys
out, stop = sys.argv[1], sys.argv[2]
looks = missing = torn = 0
while not os.path.exists(stop):
    looks += 1
    try:
        with open(os.path.join(out, "content")) as f:
            text = f.read()
    except FileNotFoundError:
        missing += 1
        continue
    generation, _, body = text.partition(":")
    torn += body != generation * 50
print(looks, missing, torn)
"""


def modes(root: Path) -> None:
    print("| umask | folder | file |\n|---|---|---|")
    for mask in (0o022, 0o002, 0o027, 0o077):
        saved = os.umask(mask)
        try:
            with replacing_folder(root / f"m{mask:o}") as new:
                (new / "metrics.json").write_text("{}")
        finally:
            os.umask(saved)
        folder = root / f"m{mask:o}"
        print(f"| {mask:04o} | {stat.filemode(folder.stat().st_mode)} | "
              f"{stat.filemode((folder / 'metrics.json').stat().st_mode)} |")


def race(root: Path, atomic: bool, replacements: int) -> tuple[int, int, int, float]:
    out, stop = root / ("atomic" if atomic else "aside"), root / "stop"
    with replacing_folder(out) as new:
        (new / "content").write_text("0:" + "0" * 50)
    reader = subprocess.Popen([sys.executable, "-c", READER, str(out), str(stop)],
                              stdout=subprocess.PIPE, text=True)
    time.sleep(0.5)
    start = time.perf_counter()
    for k in range(1, replacements + 1):
        with replacing_folder(out, atomic=atomic) as new:
            (new / "content").write_text(f"{k % 10}:" + str(k % 10) * 50)
    elapsed = time.perf_counter() - start
    stop.touch()
    looks, missing, torn = (int(x) for x in reader.communicate(timeout=60)[0].split())
    stop.unlink()
    return looks, missing, torn, elapsed / replacements


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replacements", type=int, default=2000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        modes(root)
        probe = root / "a", root / "b"
        for p in probe:
            p.mkdir()
        print(f"\nrenameat2(RENAME_EXCHANGE) available here: {exchange(*probe)}\n")
        print("| replacement | replacements | reader looks | folder missing | torn reads | "
              "per replacement [us] |\n|---|---:|---:|---:|---:|---:|")
        for atomic, name in ((True, "exchange"), (False, "rename aside")):
            looks, missing, torn, each = race(root, atomic, args.replacements)
            print(f"| {name} | {args.replacements} | {looks} | {missing} | {torn} | "
                  f"{each * 1e6:.0f} |")


if __name__ == "__main__":
    main()
