"""codegen package (see README)."""
