"""Evaluation: simulator, harness, command line."""
