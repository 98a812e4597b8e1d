site_name: kdpe-gym
site_description: Gymnasium environments, LeRobot datasets and test-time selection methods for robot learning
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            docstring_options:
              warn_missing_types: false
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
not_in_nav: |
  results/*/*.md
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Families:
      - Manipulation: manipulation.md
      - Grasping: grasping.md
      - Retrieval: retrieval.md
  - Benchmark: benchmark.md
  - Visualizer: visualizer.md
  - Reproducibility and errors: reproducibility.md
  - Extending: extending.md
  - Results:
      - Manipulation: results/manipulation.md
      - Grasping: results/grasping.md
      - Retrieval: results/retrieval.md
  - Experiments:
      - experiments/index.md
      - experiments/2026-12-16-displacement-bias-step-1000.md
      - experiments/2026-12-16-lift-mh-pauses-and-seeds.md
      - experiments/2026-12-16-lift-mh-12000-steps.md
      - experiments/2026-12-16-can-mh-12000-steps.md
      - experiments/2026-12-16-can-mh-24000-steps.md
      - experiments/2026-12-16-colour-shift-image-policies.md
      - experiments/2026-12-16-completion-diagnosis.md
      - experiments/2026-12-16-retrieval-ceilings.md
      - experiments/2026-12-18-completion-overfit.md
      - experiments/2026-12-22-completion-overfit-ablations.md
      - experiments/2026-12-22-completion-equal-compute.md
      - experiments/2026-12-22-retrieval-pretraining.md
      - experiments/2026-12-23-retrieval-scene-captions.md
      - experiments/2026-12-23-completion-ablations-frame.md
      - experiments/2026-12-22-colour-shift-reproducibility.md
  - API reference:
      - api/index.md
      - api/manipulation.md
      - api/grasping.md
      - api/completion.md
      - api/retrieval.md
      - api/selection.md
      - api/contracts.md
      - api/benchmark.md
      - api/viz.md
