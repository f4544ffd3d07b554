"""Plugins (``coevo.plugins``): a package that is not coevo adds members that every
command and every local backend uses, is recorded in the run's provenance, and is
asked for when it is missing. The worked plugin is ``examples/plugin`` (a stairs
terrain and PGPE), installed by its path (``pluginhelpers``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from clihelpers import assert_same_run, coevo
from pluginhelpers import EXAMPLE, dist_site, example_site, plugin_config, with_path

pytestmark = pytest.mark.slow  # real coevo commands, Ray clusters (the quick subset: pytest -m "not slow")


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict:
    """The environment in which the example plugin is installed."""
    return with_path(example_site(tmp_path_factory.mktemp("plugin")))


@pytest.fixture(scope="module")
def reference(installed, tmp_path_factory) -> Path:
    """A 3-generation run with the plugin's optimizer and terrain, on 2 batch workers."""
    tmp = tmp_path_factory.mktemp("reference")
    coevo("train", "-c", str(plugin_config(tmp)), "--out", str(tmp / "run"), "--workers", "2", "-q", env=installed)
    return tmp / "run"


def test_the_plugins_own_tests_pass(installed):
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(EXAMPLE / "tests")],
                       capture_output=True, text=True, env=installed, cwd=EXAMPLE, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr


def test_list_strategies_shows_plugin_members_with_their_package(installed):
    doc = json.loads(coevo("list-strategies", "--json", env=installed).stdout)
    pkg = {f: {m["name"]: m["package"] for m in members} for f, members in doc.items()}
    assert pkg["terrain"]["stairs"] == pkg["optimizer"]["pgpe"] == "coevo-example-plugin 0.1.0"
    assert pkg["terrain"]["flat"] == pkg["optimizer"]["xnes"] == "coevo"
    assert "pgpe" not in {m["name"] for m in json.loads(coevo("list-strategies", "--json").stdout)["optimizer"]}


def test_a_plugin_that_fails_to_import_is_one_line(tmp_path: Path):
    site = dist_site(tmp_path / "site", "coevo-broken", "1.0", {"broken": "coevo_broken"})
    (site / "coevo_broken.py").write_text("raise ImportError('needs a package that is not installed')\n")
    env = with_path([site])
    for args in (["list-strategies"], ["train", "--out", str(tmp_path / "run"), "--set", "budget.generations=1"]):
        p = coevo(*args, env=env, check=False)
        assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
        (line,) = p.stderr.strip().splitlines()
        assert line == ("error: plugin broken (package coevo-broken 1.0): cannot import coevo_broken: "
                        "ImportError: needs a package that is not installed")
    assert not (tmp_path / "run").exists()


def test_a_member_registered_after_the_config_is_valid_in_configs():
    code = f"""
import sys
from coevo.config import load_config
from coevo.encoders import ENCODERS
sys.path.insert(0, {str(EXAMPLE / 'src')!r})
import coevo_example  # registers pgpe and stairs now, after coevo.config
cfg = load_config(overrides=["optimizer.kind=pgpe", "optimizer.popsize=8", 'training.terrains=["stairs"]'])
print(type(cfg.optimizer).__name__, cfg.optimizer.popsize)
try:
    load_config(overrides=["optimizer.kind=pgpe", "optimizer.popsize=7"])
except ValueError as e:
    print(e)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.splitlines()
    assert out == ["PGPEConfig 8", "optimizer: symmetric sampling needs an even popsize (got 7)"]


@pytest.mark.parametrize("backend", ["batch", "process", "batch-threads"])
def test_train_resume_evaluate_with_the_plugin(installed, reference, tmp_path: Path, backend: str):
    cfg = plugin_config(tmp_path)
    part = tmp_path / "part"
    coevo("train", "-c", str(cfg), "--set", "budget.generations=2", "--out", str(part), "--workers", "2",
          "--backend", backend, "-q", env=installed)
    coevo("train", "--resume", str(part), "--set", "budget.generations=3", "--workers", "2", "--backend", backend,
          "-q", env=installed)
    assert_same_run(part, reference)  # results depend on neither the backend nor the interruption
    records = json.loads((part / "provenance.json").read_text())
    assert [r["plugins"] for r in records] == [[{"name": "example", "module": "coevo_example",
                                                 "package": "coevo-example-plugin", "version": "0.1.0"}]] * 2
    doc = json.loads(coevo("evaluate", "--archive", str(part), "--terrain", "stairs:step_height=0.1", "--steps", "30",
                           "--workers", "2", "--json", env=installed).stdout)
    (score,) = doc["groups"]["terrains"]["scores"]
    assert score["terrain"].startswith("stairs:") and score["steps"][0] > 0


def test_a_run_whose_plugin_is_missing_is_refused_in_one_line(reference, tmp_path: Path):
    want = (f"made with plugin example (package coevo-example-plugin 0.1.0), which is not installed: "
            f"pip install coevo-example-plugin")
    before = (reference / "metrics.jsonl").read_text()
    for args in (["evaluate", "--archive", str(reference)], ["compare", str(reference)],
                 ["train", "--resume", str(reference), "--set", "budget.generations=4"],
                 ["report", str(reference), "--out", str(tmp_path / "report")],
                 ["render", "--archive", str(reference), "--out", str(tmp_path / "walk.gif")]):
        p = coevo(*args, check=False)
        assert p.returncode == 2 and "Traceback" not in p.stderr, (args, p.stderr)
        (line,) = p.stderr.strip().splitlines()
        assert line.startswith("error: ") and line.endswith(want), (args, line)
    assert (reference / "metrics.jsonl").read_text() == before  # the refused resume changed nothing


def test_a_sweep_with_the_plugin(installed, reference, tmp_path: Path):
    plugin_config(tmp_path)
    sweep = tmp_path / "plugin.sweep.toml"
    sweep.write_text('base = "plugin.toml"\nseeds = [3]\nworkers = 2\n[arms.pgpe]\nset = []\n'
                     '[arms.stairs]\nset = [\'training.terrains=["stairs:step_height=0.1"]\']\n')
    coevo("sweep", str(sweep), "--out", str(tmp_path / "out"), env=installed)
    assert_same_run(tmp_path / "out" / "pgpe-s3", reference)
    assert json.loads((tmp_path / "out" / "stairs-s3" / "metrics.jsonl").read_text().splitlines()[0])["train_env"] \
        .startswith("stairs:")


@pytest.mark.ray
def test_train_and_sweep_with_the_plugin_on_two_ray_nodes(installed, reference, tmp_path: Path):
    from rayhelpers import free_port, ray_environment, ray_node

    plugin_config(tmp_path)
    sweep = tmp_path / "plugin.sweep.toml"
    sweep.write_text('base = "plugin.toml"\nseeds = [3]\nworkers = 1\n[arms.pgpe]\nset = []\n')
    with ray_environment() as env:
        env = {**env, "PYTHONPATH": installed["PYTHONPATH"]}  # both nodes' workers find the plugin
        with ray_node(env, "head", ["--head", f"--port={free_port()}", "--num-cpus=1"]) as address:
            with ray_node(env, "worker", [f"--address={address}", "--num-cpus=1"]):
                coevo("train", "-c", str(tmp_path / "plugin.toml"), "--out", str(tmp_path / "ray"), "--backend", "ray",
                      "--address", address, "--workers", "2", "-q", env=env)
                coevo("sweep", str(sweep), "--out", str(tmp_path / "sweep"), "--backend", "ray", "--address", address,
                      env=env)
    assert_same_run(tmp_path / "ray", reference)  # two actors, one per node, each with the plugin
    assert_same_run(tmp_path / "sweep" / "pgpe-s3", reference)
