"""Shared test set-up: the test folder's helper modules (NumPy references) are importable."""

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
