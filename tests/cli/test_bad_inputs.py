"""Bad input through the real CLI: one line naming the field or file and what is
wrong, a non-zero exit, no traceback, nothing written or changed."""

from __future__ import annotations

import io
import json
import resource
from pathlib import Path

import numpy as np
import pytest

from clihelpers import coevo, write_tiny

pytestmark = pytest.mark.slow  # real coevo commands (the quick subset: pytest -m "not slow")


def refused(p, needle: str) -> None:
    assert p.returncode != 0, p.stdout
    err = p.stderr.strip()
    assert "Traceback" not in p.stderr and len(err.splitlines()) == 1, err
    assert needle in err, err
    assert "allow_pickle" not in err


def files_of(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file() and p.name != ".lock"}


@pytest.mark.parametrize("setting, needle", [
    ("optimizer.sigma0=inf", "optimizer.sigma0"),
    ("optimizer.sigma0=1e308", "optimizer.sigma0"),
    ("optimizer.eta_mu=inf", "optimizer.eta_mu"),
    ("optimizer.eta_sigma=1e10", "optimizer.eta_sigma"),
    ("genome.init_high=inf", "genome.init_high"),
    ("env.healthy_z_range=[1,0]", "env.healthy_z_range"),
    ("env.healthy_z_range=[nan,1]", "env.healthy_z_range"),
    ("env.forward_reward_weight=nan", "env.forward_reward_weight"),
    ("env.forward_reward_weight=inf", "env.forward_reward_weight"),
    ("env.healthy_reward=nan", "env.healthy_reward"),
    ("env.ctrl_cost_weight=inf", "env.ctrl_cost_weight"),
    ("constraints.alpha=inf", "constraints.alpha"),
    ("training.terrains=[]", "training.terrains"),
    ("morphology.length=[0.1,inf]", "morphology.length"),
    ("morphology.length=[1e-9,1e-8]", "morphology.length"),  # bodies MuJoCo cannot build
])
def test_values_that_used_to_crash_or_make_nonsense(tmp_path: Path, setting: str, needle: str):
    out = tmp_path / "run"
    p = coevo("train", "--config", str(write_tiny(tmp_path)), "--out", str(out), "--set", setting, check=False)
    refused(p, needle)
    assert not out.exists()


def copy_run(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for name, data in files_of(src).items():
        (dst / name).write_bytes(data)
    return dst


def pickled_npz() -> bytes:
    buf = io.BytesIO()
    np.savez(buf, weights_0=np.array([{"a": 1}], dtype=object))  # an object array: stored as a pickle
    return buf.getvalue()


@pytest.mark.parametrize("name, content, command, needle", [
    ("checkpoint.npz", "cut", "resume", "checkpoint"),
    ("checkpoint.npz", b"", "resume", "checkpoint"),
    ("checkpoint.npz", b"\x93NUMPY garbage" * 50, "resume", "checkpoint"),
    ("archive.npz", "cut", "evaluate", "archive.npz"),
    ("archive.npz", b"\x00\x01 random bytes" * 40, "evaluate", "archive.npz"),
    ("archive.npz", "pickle", "evaluate", "archive.npz"),
    ("archive.json", b"[]", "evaluate", "not a coevo archive"),
    ("archive.json", b"\xff\xfe\x00garbage", "evaluate", "archive.json"),
])
def test_corrupt_run_files(finished: Path, tmp_path: Path, name: str, content, command: str, needle: str):
    run = copy_run(finished, tmp_path / "copy")
    path = run / name
    if content == "cut":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif content == "pickle":
        path.write_bytes(pickled_npz())
    else:
        path.write_bytes(content)
    before = files_of(run)
    if command == "resume":
        p = coevo("train", "--resume", str(run), "--set", "budget.generations=3", check=False)
    else:
        p = coevo("evaluate", "--archive", str(run), "--terrain", "flat", check=False)
    refused(p, needle)
    assert files_of(run) == before


@pytest.mark.parametrize("content, needle", [
    (b"\x00\x01\x02\xff\xfe binary", "not UTF-8"),
    ("seed = 1\n".encode("utf-16"), "not UTF-8"),
    ("dir", "a directory"),
])
def test_unreadable_config_files(tmp_path: Path, content, needle: str):
    cfg = tmp_path / "c.toml"
    if content == "dir":
        cfg.mkdir()
    else:
        cfg.write_bytes(content)
    refused(coevo("train", "--config", str(cfg), "--out", str(tmp_path / "run"), check=False), needle)
    assert not (tmp_path / "run").exists()


def test_a_toml_file_with_a_byte_order_mark_reads(tmp_path: Path):
    cfg = write_tiny(tmp_path, generations=1)
    cfg.write_bytes(b"\xef\xbb\xbf" + cfg.read_bytes())
    coevo("train", "--config", str(cfg), "--out", str(tmp_path / "run"), "--workers", "1", "-q")
    assert (tmp_path / "run" / "checkpoint.npz").is_file()


def test_a_full_disk_is_one_line(tmp_path: Path):
    """A file-size limit (``ulimit -f``) below the checkpoint's size: the write fails."""
    import subprocess

    from clihelpers import entry_point

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))

    p = subprocess.run([*entry_point(), "train", "--config", str(write_tiny(tmp_path)), "--out", str(tmp_path / "run"),
                        "--workers", "1", "-q"], capture_output=True, text=True, preexec_fn=limit, timeout=300)
    refused(p, "File too large")


@pytest.mark.parametrize("suffix, needle", [(".gif", "File too large"), (".mp4", "is the disk full?")])
def test_a_full_disk_during_a_render_is_one_line_and_leaves_no_file(finished: Path, tmp_path: Path, suffix, needle):
    """GIF: encoded in memory, so the failed write is one error (imageio's writer used to
    raise again from its destructor). MP4: ffmpeg's exit status is not checked by imageio,
    so the frames written are counted; a cut video is never renamed into place."""
    import subprocess

    from clihelpers import entry_point

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (8_000, 8_000))

    out = tmp_path / f"x{suffix}"
    p = subprocess.run([*entry_point(), "render", "--archive", str(finished), "--seconds", "2", "--out", str(out), "-q"],
                       capture_output=True, text=True, preexec_fn=limit, timeout=300)
    refused(p, needle)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, needle", [
    (["render", "--seed", "-1", "--out", "x.gif"], "--seed"),
    (["render", "--width", "100000", "--out", "x.gif"], "--width"),
    (["render", "--width", "0", "--out", "x.gif"], "--width"),  # 0 is not the default size
    (["render", "--height", "0", "--out", "x.gif"], "--width"),  # the message names width and height
])
def test_render_arguments(finished: Path, tmp_path: Path, args, needle: str):
    p = coevo(*args[:1], "--archive", str(finished), *args[1:], cwd=tmp_path, check=False)
    refused(p, needle)
    assert not (tmp_path / "x.gif").exists()


def test_render_terrain_writes_png_only(tmp_path: Path):
    p = coevo("render-terrain", "flat", "--out", str(tmp_path / "x.jpg"), check=False)
    refused(p, ".png")
    assert not (tmp_path / "x.jpg").exists()


def test_compare_passes_over_a_cut_metrics_line(finished: Path, tmp_path: Path):
    run = copy_run(finished, tmp_path / "copy")
    m = run / "metrics.jsonl"
    m.write_text(m.read_text() + '{"generation": 2, "tot')
    p = coevo("compare", str(run), "--no-evaluate", "--json")
    assert json.loads(p.stdout)["runs"][0]["generations"] == 2


@pytest.mark.parametrize("command", ["train", "report", "render", "render-terrain"])
def test_an_output_under_a_file_is_one_line(finished: Path, tmp_path: Path, command: str):
    """``--out`` below a regular file cannot be created: one line naming it, before any work."""
    blocker = tmp_path / "afile"
    blocker.write_bytes(b"keep")
    args = {
        "train": ["train", "--config", str(write_tiny(tmp_path)), "--out", str(blocker / "run"), "-q"],
        "report": ["report", str(finished), "--out", str(blocker / "rep"), "--no-evaluate", "-q"],
        "render": ["render", "--archive", str(finished), "--out", str(blocker / "x.gif")],
        "render-terrain": ["render-terrain", "flat", "--out", str(blocker / "x.png")],
    }[command]
    p = coevo(*args, check=False)
    refused(p, str(blocker))
    assert blocker.read_bytes() == b"keep"


def test_mujoco_writes_no_log_into_the_working_directory(tmp_path: Path):
    """A blow-up is read from MjData's warning counters (it ends the episode as
    non_finite); MuJoCo's default handler would also append it to MUJOCO_LOG.TXT in
    the working directory and print it."""
    import subprocess
    import sys

    code = ("import coevo.body.physics, mujoco\n"
            "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><freejoint/><geom size=\".1\"/>"
            "</body></worldbody></mujoco>')\n"
            "d = mujoco.MjData(m); d.qvel[:] = 1e200; mujoco.mj_step(m, d)\n"
            "assert d.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number == 1\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout == "" and list(tmp_path.iterdir()) == []
