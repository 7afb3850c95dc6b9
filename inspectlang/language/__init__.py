"""The .insp language: AST (the embedded DSL), parser, printer, dry-run expansion."""
