# The user guide: `mkdocs build --strict` (tests/test_docs.py builds it), `mkdocs serve`.
site_name: insbench
site_description: a test bench for navigation-grade (ship's) strapdown inertial navigation systems
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  generate.py
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - tables
  - admonition
  - toc: {permalink: true}
  - pymdownx.superfences
validation:
  links: {not_found: warn, anchors: warn, absolute_links: warn, unrecognized_links: warn}
  nav: {omitted_files: warn, not_found: warn}
nav:
  - Home: index.md
  - Install and test: install.md
  - Workflows:
      - Reproduce the paper: reproduce-the-paper.md
      - Write a scenario: scenarios.md
      - Aided navigation: aided-navigation.md
      - Test my filter: test-my-filter.md
      - Size a spec: size-a-spec.md
      - Rotation and gravity: rotation-and-gravity.md
      - Outputs, verdicts, recordings: outputs.md
  - Reference:
      - Scenario fields: reference/scenario.md
      - Command line: reference/cli.md
      - The filter interface: filters.md
      - The error model and the paper's indices: error-model.md
      - Requirements analysis: requirements.md
      - What is in the package: package.md
      - Architecture: architecture.md
