"""require_mujoco: a failed ``import mujoco`` names MUJOCO_GL only when the backend is to blame."""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys

import pytest

from coevo.cli._errors import require_mujoco


class _FailingImport(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """``import mujoco`` fails as pybind11 reports an exception in a module's init:
    ``ImportError("initialization failed")`` raised from it."""

    def __init__(self, cause: BaseException) -> None:
        self.cause = cause

    def find_spec(self, name, path, target=None):
        return importlib.machinery.ModuleSpec(name, self) if name == "mujoco" else None

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        raise ImportError("initialization failed") from self.cause


def _failing(monkeypatch, cause: BaseException) -> None:
    monkeypatch.delitem(sys.modules, "mujoco", raising=False)  # put back afterwards
    monkeypatch.setattr(sys, "meta_path", [_FailingImport(cause), *sys.meta_path])
    monkeypatch.setenv("MUJOCO_GL", "egl")


def test_a_ctrl_c_during_the_import_is_a_ctrl_c_not_a_backend_message(monkeypatch):
    _failing(monkeypatch, KeyboardInterrupt())
    with pytest.raises(KeyboardInterrupt):
        require_mujoco()


def test_a_backend_that_fails_is_named(monkeypatch, capsys):
    import typer

    _failing(monkeypatch, OSError("libEGL.so.1: cannot open shared object file"))
    with pytest.raises(typer.Exit):
        require_mujoco()
    assert "MUJOCO_GL=egl: MuJoCo cannot load this OpenGL backend" in capsys.readouterr().err
