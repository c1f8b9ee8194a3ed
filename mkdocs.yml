# The documentation site: pip install -e '.[docs]', then 'mkdocs serve' or 'mkdocs build --strict'.
# The block reference pages (docs/blocks/) are generated: python -m blockrun.engine.app.docgen
site_name: blockrun
site_description: Fixed-step block-diagram simulation from YAML
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    primary: indigo
nav:
  - Getting started: index.md
  - Diagram format: format.md
  - Plots and pictures: plots.md
  - Semantics: semantics.md
  - Embedding: embedding.md
  - Writing a block: extending.md
  - Architecture: architecture.md
  - Flying it live: live.md
  - Editing diagrams: editor.md
  - FMI export and the C backend: fmi.md
  - Block reference:
      - blocks/index.md
      - Arithmetic: blocks/arithmetic.md
      - Continuous: blocks/continuous.md
      - Co-simulation: blocks/cosimulation.md
      - Discrete: blocks/discrete.md
      - Expression: blocks/expression.md
      - Filters: blocks/filters.md
      - Joystick: blocks/joystick.md
      - Logic: blocks/logic.md
      - Ports: blocks/ports.md
      - Quadcopter: blocks/quadcopter.md
      - Routing: blocks/routing.md
      - Sensors: blocks/sensors.md
      - Sources: blocks/sources.md
      - Trigonometric: blocks/trigonometric.md
      - Vector: blocks/vector.md
  - The quadcopter: quadcopter.md
  - Trajectory tracking: tracking.md
  - Real sensors and filters: sensors.md
  - "Scale: many runs on many machines": scale.md
  - Errors: errors.md
  - Resource limits: limits.md
  - Benchmarks: benchmarks.md
exclude_docs: |
  figures/*.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
