"""Shared by every test directory: ``tests/`` is on ``sys.path`` (pytest's default
import mode puts a root conftest's folder there), so tests import ``clihelpers``."""
