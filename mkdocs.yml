site_name: usm-qp
docs_dir: docs
strict: true
nav:
  - Home: index.md
  - Installation: installation.md
  - The robot: robot.md
