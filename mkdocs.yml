# The rendered reference: `make docs` builds it offline into site/ (mkdocs build --strict:
# every warning is an error; a test builds it too).
site_name: lmorph
site_description: L-system grown mass-spring networks for morphological computation
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
  navigation_depth: 3
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - fenced_code
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            # NumPy style (the convention for new docstrings); older Google-style sections
            # (Args:, Raises:) are recognised per docstring and render as sections too
            docstring_style: auto
            docstring_options:
              default: numpy
              style_order: [numpy, google]
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
nav:
  - Home: index.md
  - User guide:
      - Python API: api.md
      - Experiments: experiment.md
      - Grammars: grammar.md
      - Growth: growth.md
      - Physics: physics.md
      - Control: control.md
      - Studies: study.md
      - Evolution: evolution.md
      - Studio: studio.md
      - Network format: network-format.md
      - Limits: limits.md
      - Architecture: architecture.md
      - Status: status.md
  - Lab notebook:
      - notes/index.md
      - Measurements: notes/measurements.md
      - Tried and not kept: notes/tried.md
  - API reference:
      - lmorph: reference/lmorph.md
      - lmorph.config: reference/config.md
      - lmorph.experiment: reference/experiment.md
      - lmorph.growth: reference/growth.md
      - lmorph.network: reference/network.md
      - lmorph.baselines: reference/baselines.md
      - lmorph.study: reference/study.md
      - lmorph.evolve: reference/evolve.md
      - lmorph.errors: reference/errors.md
