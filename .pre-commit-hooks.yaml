# pre-commit hooks for .insp programs (docs/editors.md shows a .pre-commit-config.yaml).
- id: inspectlang-fmt
  name: inspectlang fmt --check
  description: fail (with a diff) when a .insp program is not in the canonical format
  entry: inspectlang fmt --check --quiet
  language: python
  files: \.insp$
- id: inspectlang-fmt-write
  name: inspectlang fmt
  description: rewrite .insp programs in the canonical format
  entry: inspectlang fmt --quiet
  language: python
  files: \.insp$
- id: inspectlang-check
  name: inspectlang check
  description: check .insp programs against the nearest library.toml (or args --library PATH)
  entry: inspectlang check --quiet
  language: python
  files: \.insp$
