# The documentation site: `make docs` (mkdocs-material) into out/site/, every link checked (--strict).
site_name: SPADER Cell
docs_dir: docs
site_dir: out/site
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions: [tables, toc, admonition, pymdownx.superfences]
nav:
  - Home: index.md
  - The planning contract: contract.md
  - A cell's layout: layout.md
  - The cell: cell.md
  - Safety: safety.md
  - Working beside the operator: collaboration.md
  - Production: production.md
  - Parts: parts.md
  - The real controller: controller.md
  - Tags: tags.md
  - The flight record: record.md
  - Design: design.md
  - Benchmarks: benchmarks.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
