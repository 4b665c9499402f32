"""Where the shipped robot descriptions, scenes and scenario files live: package data.

They are installed with the package (``usm_qp/data/``) and found with
:mod:`importlib.resources`, so a wheel installed anywhere has them. In a checkout the
top-level ``robots/`` and ``tasks/`` folders are symbolic links to ``usm_qp/data/robots``
and ``usm_qp/data/tasks`` (one copy of each file, browsable where the layout promises).
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

DATA_DIR = Path(str(files("usm_qp") / "data"))
ROBOTS_DIR = DATA_DIR / "robots"
SCENES_DIR = ROBOTS_DIR / "scenes"
TASKS_DIR = DATA_DIR / "tasks"  # the shipped scenario files
DEFAULT_ROBOT = ROBOTS_DIR / "eely.xml"
