# The docs site: `mkdocs build --strict` (CI runs it after ruff), `mkdocs serve` to read it.
# Pages under docs/; the API pages are drawn from the docstrings by mkdocstrings.
site_name: zonoenv
site_description: A PettingZoo multi-robot environment and the abstraction-based REG/DET controller
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  *.py
hooks:
  - docs/hooks.py
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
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
            show_root_full_path: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
nav:
  - Home: index.md
  - Environment: env.md
  - Scenarios:
      - Schema and generators: scenarios.md
      - Gallery: gallery.md
      - Tasks (LTLf): tasks.md
  - Controller:
      - REG/DET and its guarantees: controller.md
      - Realisability: realisability.md
      - Arrival: arrival.md
      - Reproducing the paper: reproduction.md
  - Training: training.md
  - Benchmarks:
      - Figures: benchmarks.md
      - Offline stage performance: performance-offline.md
      - Kernels performance: performance-kernels.md
      - zonoenv bench: bench.md
      - Measurement log: measurement-log.md
      - Bench summary (2026-12-15): bench_summary.md
      - Abstraction rows (2026-12-24): bench_abstraction_summary.md
      - Families (2026-12-15): bench_families_summary.md
  - Files, memory and trust: files-memory-trust.md
  - Development: development.md
  - API: api.md
  - Changelog: changelog.md
