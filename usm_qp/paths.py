"""Where the shipped robot descriptions, scenes and scenario files live."""

from __future__ import annotations

from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
ROBOTS_DIR = PROJECT_ROOT / "robots"
SCENES_DIR = ROBOTS_DIR / "scenes"
TASKS_DIR = PROJECT_ROOT / "tasks"
DEFAULT_ROBOT = ROBOTS_DIR / "eely.xml"
