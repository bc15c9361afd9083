site_name: funnel_mj
site_description: A MuJoCo testbed for non-identifier based adaptive control
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - admonition
  - attr_list
  - md_in_html
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true
  - mkdocs-click
exclude_docs: |
  *.py
  *.toml
  results/*.json
not_in_nav: |
  /README.md
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Reference:
      - Scenario files: reference/scenario.md
      - Command line: reference/cli.md
      - Python API: reference/api.md
      - Code layout: reference/layout.md
      - How the engine works: reference/engine.md
      - Errors, interrupts and exit codes: errors.md
  - How-tos:
      - Your own controller: howto/controller.md
      - Your own robot: howto/robot.md
      - Sweeps, locally and on Dask: howto/sweeps.md
      - Reading runs from Python: howto/reading-runs.md
      - Figures from runs and sweeps: report.md
      - Disturbances and realistic sensors: disturbances.md
      - The settle phase and its handover: handover.md
      - The dm_env environment: howto/dm-env.md
      - Tutorial: howto/tutorial.md
  - Results:
      - The paper's robot experiment: results/paper.md
      - Two-mass servo: results/two-mass.md
      - Robustness: robustness.md
      - Saturation and computed torque: saturation.md
      - The funnel family: funnel_family.md
      - Controller rate: sampling.md
      - ACC benchmark: acc92.md
      - "Benchmark: every law, its tuning declared": results/benchmark.md
      - Speed: results/speed.md
      - Speed against MuJoCo itself: bench_mujoco.md
  - Models:
      - Manutec r3 arm: models/manutec_r3.md
      - Two-mass servo: models/two_mass.md
      - ACC benchmark plant: models/acc92.md
