import sys
from pathlib import Path

# tests/mpref.py (the mpmath references) is imported by name from the tests.
sys.path.insert(0, str(Path(__file__).parent))
