"""Shared by every test directory: ``tests/`` is on ``sys.path`` (pytest's default
import mode puts a root conftest's folder there), so tests import ``clihelpers``."""

import pytest


@pytest.fixture(scope="session")
def finished(tmp_path_factory):
    """A two-generation tiny run, trained once per session. Tests that change it copy it first."""
    from clihelpers import coevo, write_tiny

    tmp = tmp_path_factory.mktemp("finished")
    run = tmp / "run"
    coevo("train", "--config", str(write_tiny(tmp, generations=2)), "--out", str(run), "--workers", "1", "-q")
    return run
