"""The shipped Lark grammar (this folder is installed as inspectlang.grammar)."""
