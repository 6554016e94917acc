"""Puts this folder on sys.path, for tests_helpers_fmu."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
