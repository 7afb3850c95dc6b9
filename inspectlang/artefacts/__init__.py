"""The files the pipeline hands on, one module each: its schema, its reader and its writer."""
