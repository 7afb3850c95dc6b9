"""`python -m inspectlang` runs the command-line interface."""

from inspectlang.cli import main

raise SystemExit(main())
