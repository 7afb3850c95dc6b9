"""Shipped rigs, example programs and models (installed as inspectlang.stdlib)."""
