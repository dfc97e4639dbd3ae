"""Test-wide settings."""
import os

from hypothesis import settings

# CI draws the same examples on every run (a failure there is reproducible);
# locally hypothesis explores new ones each time.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
