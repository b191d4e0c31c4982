site_name: kpndepth
site_description: Rainy-image synthesis, kernel-prediction deraining and depth in the rain.
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Training at scale: training.md
  - rainaug: rainaug.md
  - Physical rain: physical-rain.md
  - Using the gradients: gradients.md
  - Integrations:
      - kornia: integrations/kornia.md
      - albumentations: integrations/albumentations.md
      - numpy and DataLoaders: integrations/numpy.md
      - torchvision: integrations/torchvision.md
  - Restorers: restorers.md
  - Restorer results: restorer-results.md
  - Benchmarks: benchmarks.md
  - depth: depth.md
  - Reproducing the paper: reproduce.md
  - Generated report: results/README.md
  - Speed: speed.md
  - Reliability: reliability.md
  - Development: development.md
  - Training log: training-log.md
  - API:
      - rainaug: api/rainaug.md
      - kpn: api/kpn.md
      - depth: api/depth.md
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_", "!^main$"]  # private helpers and CLI entry points stay off
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2
