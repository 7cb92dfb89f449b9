# The documentation site: `pip install -e '.[docs]'`, then `mkdocs serve` (live preview) or
# `mkdocs build --strict --site-dir /tmp/derive-site` (what CI runs). Pages live in docs/;
# tests/test_docs.py runs every python block of every page.
site_name: derive
site_description: A robot arm's DH table or URDF to closed-form kinematics, dynamics and generated code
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
  palette:
    - scheme: default
      primary: blue grey
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      primary: blue grey
      toggle:
        icon: material/brightness-4
        name: Light mode

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Robot files: robot-files.md
  - Commands: commands.md
  - Generated modules: generated-modules.md
  - Dynamics: dynamics.md
  - Identification: identification.md
  - Inverse kinematics: inverse-kinematics.md
  - Optimisation with CasADi: optimization.md
  - LaTeX write-up: latex.md
  - Workspace on Dask: workspace.md
  - Verify and URDF export: verify.md
  - Untrusted input: untrusted-input.md
  - Performance: performance.md
  - The seed study: seed-study.md
  - Development: development.md
  - API reference: api.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.inlinehilite
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
