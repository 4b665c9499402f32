site_name: usm-qp
docs_dir: docs
strict: true
nav:
  - Home: index.md
  - Installation: installation.md
  - Tutorial: tutorial.md
  - The robot: robot.md
  - Scenarios: scenarios.md
  - Scenario file reference: scenario_reference.md
  - Swapping QP back-ends: solvers.md
  - Hydrodynamics: hydrodynamics.md
  - Simulation: simulation.md
  - Collision geometry: collision.md
  - Benchmarks:
      - Micro benchmarks: benchmarks.md
      - Scenario benchmark (quick): bench/bench.md
      - Every scenario x resolution: scenarios_bench/bench.md
      - Benches on a Dask cluster: dask.md
  - Reliability: reliability.md
  - Thesis to code: thesis_map.md
  - Architecture: architecture.md
