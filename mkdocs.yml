site_name: growpath
site_description: Optimal geometric paths of robot arms amid obstacles, with the arm's dynamics in the cost
docs_dir: docs
site_dir: site
strict: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The problem file: problem-file.md
  - Robots: robots.md
  - Goals: goals.md
  - Scenes and meshes: scenes.md
  - The certificate: certificate.md
  - The global search: search.md
  - Retiming and export: retiming.md
  - Batches and Ray: batches.md
  - The method: method.md
  - Benchmarks: benchmarks.md
  - Development: development.md
  - API reference: api.md

theme:
  name: material
  font: false            # no web fonts: the site reads offline
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:      # --8<-- "examples/park1997.toml" includes a file of the repository
      base_path: ["."]
      check_paths: true     # a missing file is an error

hooks:
  - mkdocs_hooks.py       # the docstrings' :func:`...` roles as plain code

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [python]
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            docstring_style: sphinx
            filters: ["!^_"]
            heading_level: 2

# A broken link, a link to a missing anchor, or a file in docs/ that no page of the nav lists is
# an error under --strict.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  not_found: warn
