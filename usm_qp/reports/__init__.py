"""Reports of runs: figures (matplotlib) and videos (MuJoCo offscreen rendering)."""
