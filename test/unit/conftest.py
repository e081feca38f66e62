"""Unit tests import the library from the sourced workspace, or straight from src/."""
import os
import sys

try:
    import progetto_esame  # noqa: F401  (the workspace's, which also has .msg)
except ImportError:
    sys.path.insert(0, os.path.normpath(os.path.join(os.path.dirname(__file__), '..', '..', 'src')))
