site_name: robustlmi + f16
site_description: Probabilistic and deterministic robust LMI synthesis on CVXPY, and the F-16 LPV study
repo_name: robustlmi
docs_dir: docs
nav:
  - Home: index.md
  - Theory: theory.md
  - Tutorial: tutorial.md
  - Synthesis for your own plant: own_plant.md
  - F-16 reproduction: reproduction.md
  - "P(20) investigation": p20.md
  - Uncertain F-16 model: uncertain_model.md
  - "Many coefficients: the study": study.md
  - Running on a cluster: cluster.md
  - Benchmarks: benchmarks.md
  - Layout of f16: layout.md
  - API reference:
      - robustlmi: api/robustlmi.md
      - robustlmi.lpv: api/lpv.md
      - f16: api/f16.md
theme:
  name: material
  features:
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
extra_javascript:
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
