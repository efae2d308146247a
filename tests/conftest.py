import os
import sys

# tests/helpers.py and tests/oracle are imported by the tests as plain modules.
sys.path.insert(0, os.path.dirname(__file__))
