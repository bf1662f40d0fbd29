# The documentation site: `mkdocs build --strict` (pip install -e '.[docs]'); `mkdocs serve` to preview.
# docs/reference/ is generated: `python tools/gen_docs.py` (tests/e2e/test_docs_generated.py says when it is stale).
site_name: benchbin
site_description: An open benchmark harness for robot bin-picking grasp policies (Dex-Net 2.1 rebuilt)
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

# Pages outside the nav (the findings beyond findings/index.md, which links them) are built and only
# reported at info level; a link to a missing page or anchor is a warning, so --strict fails on it.
validation:
  nav:
    omitted_files: info
    not_found: warn
    absolute_links: info
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

not_in_nav: |
  /findings/*.md

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guides:
      - protocols.md
      - protocol-versions.md
      - object-sets.md
      - backends.md
      - grasp-analysis.md
      - policies.md
      - subprocess-policies.md
      - datasets-and-training.md
      - tables.md
      - reproduce.md
      - claims.md
      - real-images.md
      - reports.md
      - results-store.md
      - heaps.md
      - replays-and-audit.md
  - Built-in policies:
      - policies/random.md
      - policies/force-closure.md
      - policies/supervisor.md
      - policies/gqcnn.md
      - policies/dexnet-2.0.md
      - policies/dexnet-2.1.md
      - policies/svm.md
      - policies/rf.md
      - policies/subprocess.md
  - Robot cell:
      - rig.md
      - rig-safety.md
  - Reference:
      - reference/protocol.md
      - reference/cli.md
      - reference/api.md
  - Project:
      - architecture.md
      - platforms.md
      - parameters.md
  - Findings:
      - findings/index.md

markdown_extensions:
  - abbr
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.superfences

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
            show_root_full_path: true
            show_symbol_type_heading: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_signature_annotations: true
            show_if_no_docstring: true
            separate_signature: true
