"""Tests of the .insp language: parser, printer, expansion, CLI, highlighting."""
