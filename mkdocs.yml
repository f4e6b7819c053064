# The documentation site: `make docs` builds it into build/site with --strict.
site_name: quad-attitude
site_description: >-
  Quadrotor attitude-control Gymnasium environments, the tabulated one-step prediction-map
  controller of "A numerical approach for attitude control of a quadrotor", classical, predictive
  and RL baselines, and an evaluation CLI.
docs_dir: docs
site_dir: build/site
exclude_docs: |
  *.py
strict: true
theme:
  name: material
  font: false  # no web fonts: the site reads offline
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments:
      - Overview: environments/index.md
      - Flip-v1: environments/flip.md
      - AttitudeTracking-v1: environments/attitude-tracking.md
      - Hover-v1: environments/hover.md
      - TaskMix-v1: environments/task-mix.md
  - Vehicles and disturbances: vehicles.md
  - Controllers:
      - The tabulated controller: tabulated.md
      - Classical, MPC and learned: controllers.md
      - The planner and the physical limits: planner.md
      - Export to C: export.md
  - Training:
      - Training: training.md
      - Shipped policies: models.md
      - ppo_flip: models/ppo_flip/README.md
      - ppo_general: models/ppo_general/README.md
      - ppo_student: models/ppo_student/README.md
      - ppo_student_small: models/ppo_student_small/README.md
  - Evaluation:
      - Evaluation: evaluation.md
      - Results: results.md
      - Findings: findings.md
      - Benchmarks: benchmarks.md
  - API reference:
      - quad_env: api/quad_env.md
      - controllers: api/controllers.md
      - train: api/train.md
      - evaluate: api/evaluate.md
  - Contributing: contributing.md
  - Changelog: changelog.md
hooks:
  - docs/hooks.py
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: null
            extensions:
              - docs/griffe_quad.py:QuadDocs
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            separate_signature: true
            show_signature_annotations: true
# Every link and anchor is checked: with --strict a broken one fails the build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
