site_name: fllwr_gym
site_description: Tune the landing controller of the four-legged lunar landing and walking robot FLLWR in MuJoCo.
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            show_source: false
            show_root_heading: true
            heading_level: 3
            docstring_style: sphinx
            members_order: source
            filters: ["!^_"]
validation:
  nav:
    # docs/constraints.md is generated from the code (fllwr_gym.fllwr.objectives); the nav lists it where present.
    not_found: info
    omitted_files: warn
  links:
    not_found: warn
    anchors: warn
nav:
  - Home: index.md
  - Installation: install.md
  - Guides:
      - The environment: env.md
      - Landing constraints: constraints.md
      - Sweeps, storage and the dashboard: sweeps.md
      - The atlas: atlas.md
      - Robust sets and envelopes: robust.md
      - Faults and imperfect sensors: faults.md
      - Terrain and touchdown: terrain.md
      - Policies, training and the zoo: policies.md
      - Many landings: batch.md
      - The paper and the rig: paper.md
      - The rig experiment: rig.md
      - The model and its provenance: model.md
      - Architecture: architecture.md
      - The impedance lander: impedance_leg.md
      - Errors and bad input: errors.md
  - Results:
      - The slope demo: results/slope-demo.md
      - Paper reproduction: results/paper.md
      - Samplers: results/samplers.md
      - Robust sets: results/robust.md
      - Envelopes: results/envelopes.md
      - Faults and fault tolerance: results/faults.md
      - Policies compared: results/policies.md
      - Contextual BO: results/contextual-bo.md
      - Closed-loop policies: results/closed-loop.md
  - Performance: performance.md
  - API reference: api.md
  - Development: development.md
  - Citing: citing.md
  - Changelog: changelog.md
