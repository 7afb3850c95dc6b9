"""Every figure (matplotlib, PNG/GIF): one module per pipeline stage, one function per picture."""
