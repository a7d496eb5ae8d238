# The documentation site: `pip install -e '.[docs]' && mkdocs build --strict` (CI builds it so,
# warnings as errors); `mkdocs serve` to read it locally. Pages in docs/, the API reference from
# the docstrings (mkdocstrings), the notebook with its stored outputs (mkdocs-jupyter), the shipped
# campaign's REPORT.md and figures taken from data/ as they are (docs/hooks.py).
site_name: bagnoldwf
site_description: Sheared soft disks at the jamming transition in LAMMPS, and the critical scaling of their Bagnold rheology (Vågberg, Olsson, Teitel, PRE 93, 052902 (2016))
site_dir: build/site
strict: true
exclude_docs: |
  hooks.py
  griffe_roles.py
hooks:
  - docs/hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      check_paths: true
plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: false  # the stored outputs (tests/test_notebook.py checks they are a full run's)
      cache_dir: build/mkdocs-jupyter
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_submodules: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            extensions:
              - docs/griffe_roles.py:SphinxRoles
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - One run: running.md
      - Campaigns: campaigns.md
      - A cluster: cluster.md
      - The analysis: analysis.md
      - Figures: figures.md
      - What accuracy costs: accuracy.md
      - The model and its scenes: model.md
      - Contact forces and numerics: formulations.md
      - Safety: safety.md
      - Tests: testing.md
  - Results:
      - The shipped campaigns: results.md
      - REPORT.md, N = 4096: data/vot2016-n4096/REPORT.md
      - REPORT.md, N = 1024: data/vot2016-n1024/REPORT.md
      - The analysis notebook: notebooks/analysis_walkthrough.ipynb
  - For developers:
      - The module map: developers.md
      - API reference:
          - reference/index.md
          - bagnoldwf: reference/bagnoldwf.md
          - bagnoldwf.store: reference/store.md
          - bagnoldwf.engine: reference/engine.md
          - bagnoldwf.campaign: reference/campaign.md
          - bagnoldwf.studies: reference/studies.md
          - bagnoldwf.cli: reference/cli.md
          - bagnold_analysis: reference/analysis.md
