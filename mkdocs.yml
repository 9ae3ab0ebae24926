# The documentation site: `mkdocs build --strict` (the test suite builds it: tests/test_docs_site.py).
site_name: vestim
site_description: Vehicle state estimation (vx, vy, yaw rate) from ESP sensors
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false  # the built site opens from the file system too

theme:
  name: material
  font: false  # no web fonts fetched from elsewhere: the site works offline
  features:
    - navigation.sections
    - navigation.top
    - search.highlight
    - content.code.copy

extra:
  generator: false

hooks:
  - tools/site_hooks.py  # adds the CHANGELOG and the getting-started notebook from outside docs/

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            filters: public
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
            show_bases: false  # the base classes are internal (KalmanStreaming)

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true  # a missing snippet fails the build

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started:
      - Install and first runs: getting-started.md
      - What vestim does, in figures: overview.md
      - The notebook: notebook.md
      - Your own car in five steps: real-data.md
  - Using vestim:
      - Recorded drives: logs.md
      - Comparing estimators: compare.md
      - Unknown road friction: friction.md
      - Uncertainty: uncertainty.md
      - Reports: report.md
      - Sweeps: sweep.md
      - Reliability: reliability.md
      - Stability: stability.md
      - C99 and FMU: deploy.md
  - The model:
      - Scenarios: scenarios.md
      - The paper's errata: deviations.md
      - Generalization: generalization.md
      - Performance: performance.md
      - Architecture: architecture.md
      - Design and tests: design.md
  - API reference: api.md
  - Changelog: changelog.md
