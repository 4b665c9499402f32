site_name: usm-qp
docs_dir: docs
strict: true
exclude_docs: |
  hooks/
nav:
  - Home: index.md
  - Installation: installation.md
  - Tutorial: tutorial.md
  - The robot: robot.md
  - Scenarios: scenarios.md
  - Scenario file reference: scenario_reference.md
  - Results folders: results.md
  - Watching runs (viewer, video, replay): viewer.md
  - Swapping QP back-ends: solvers.md
  - Hydrodynamics: hydrodynamics.md
  - Simulation: simulation.md
  - Collision geometry: collision.md
  - Benchmarks:
      - Micro benchmarks: benchmarks.md
      - Scenario benchmark (quick): bench/bench.md
      - Every scenario x resolution: scenarios_bench/bench.md
      - The full bench (306 runs): full_bench/bench.md
      - Benches on a Dask cluster: dask.md
  - Reliability: reliability.md
  - Thesis to code: thesis_map.md
  - Architecture: architecture.md
  - API reference:
      - Overview: api/index.md
      - Kinematics: api/kinematics.md
      - Tasks: api/tasks.md
      - Stacks: api/stack.md
      - Resolutions: api/resolutions.md
      - QP back-ends: api/solvers.md
      - Collision: api/collision.md
      - Guidance: api/guidance.md
      - Control: api/control.md
      - Simulation: api/simulation.md
      - Scenarios and results: api/scenarios.md
      - Viewer, video and replay: api/reports.md
      - Benches: api/bench.md
      - Command line: api/cli.md
      - Foundation: api/foundation.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            extensions:
              - docs/hooks/rst_roles.py:RstRoles
            show_submodules: true
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_if_no_docstring: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            separate_signature: true
            show_signature_annotations: false
