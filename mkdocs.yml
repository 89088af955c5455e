site_name: fohflc-gym
site_description: >-
  Fractional-order hybrid fuzzy logic control of a two-link arm as a Gymnasium benchmark, with
  controller policies, tuner plugins, RL baselines and the studies that compare them.
repo_name: fohflc-gym
docs_dir: docs
site_dir: site
strict: true
# Only pages and figures: the runs' raw records (JSON, CSV, checkpoints) stay in the repository.
exclude_docs: |
  *.json
  *.csv
  *.npz
  *.pkl
  *.zip
  **/tuning/
  **/cells/
not_in_nav: |
  results/**/*.md

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.arithmatex:
      generic: true

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            heading_level: 2

validation:
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - The environment: env.md
  - Controllers: controllers.md
  - A new control law: new-law.md
  - Tuning: tuners.md
  - Reinforcement learning: rl.md
  - Studies: studies.md
  - Reproducibility: reproducibility.md
  - Design:
      - Layers and owners: design.md
      - Modelling assumptions: assumptions.md
      - Scaling out: scaling.md
  - Results:
      - results/index.md
      - Reproduction of the paper: results/reproduce/report.md
      - Beyond the paper (baselines): results/reproduce/beyond_paper.md
      - Deployment study: results/deployment/README.md
      - Robustness study: results/robustness/README.md
      - Tuner comparison: results/tuners/README.md
      - RL baselines: results/rl/README.md
      - C export: results/export/README.md
  - API reference:
      - fohflc_gym: api/fohflc_gym.md
      - agents: api/agents.md
      - tuners: api/tuners.md
