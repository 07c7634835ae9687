site_name: auv-cosim
site_description: Tracking controllers of an under-actuated AUV (Santhakumar & Asokan) as FMI co-simulation components
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
  navigation_depth: 3
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition
  - attr_list
# The API reference is generated from the docstrings (mkdocstrings, Python handler: Google-style
# sections, Markdown text; the names of auv_cosim.api's __all__).
plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            show_if_no_docstring: false
            merge_init_into_class: true
            heading_level: 2
# Every page is in the nav and every link and anchor resolves: `mkdocs build --strict` fails otherwise
# (tests/test_docs.py).
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - User guide:
      - Installing: guide/install.md
      - Scenarios: guide/scenarios.md
      - Command line: guide/cli.md
      - Result files: guide/outputs.md
      - The FMUs: guide/fmus.md
      - Your own controller FMU: guide/own-controller.md
      - The FMUs in other tools: guide/other-tools.md
      - Tuning, sweeps and clusters: guide/studies.md
      - The Python API: guide/python.md
  - Python API reference: reference/api.md
  - The model: model.md
  - Results: results.md
  - Design: design.md
  - Trajectories: trajectories.md
  - Performance: performance.md
  - Reliability: reliability.md
