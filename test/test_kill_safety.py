"""SIGKILL in the middle of `data synth`, `demo` and training: a half-written artifact is never taken as valid,
and earlier work survives."""
from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from synthesis_tiny import write_tiny_checkpoints

REPO = Path(__file__).resolve().parents[1]
RUN = "import sys; from dechoi_ros.cli import main; sys.exit(main(sys.argv[1:]))"


def _env() -> dict:
    env = dict(os.environ, HF_HUB_OFFLINE="1", TRANSFORMERS_OFFLINE="1", OMP_NUM_THREADS="1", MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "test"), env.get("PYTHONPATH", "")])
    return env


def _dechoi(*argv: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", RUN, *argv], cwd=REPO, env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _kill_when(proc: subprocess.Popen, ready, timeout: float = 120.0) -> bool:
    """SIGKILL ``proc`` as soon as ``ready()`` holds; False when it ended first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        if ready():
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            return True
        time.sleep(0.005)
    proc.kill()
    proc.wait()
    pytest.fail("the process never reached the point to kill it at")


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_kill_during_data_synth_keeps_the_old_dataset(tmp_path):
    from dechoi_ros.data.fbm_loader import load_split

    out = tmp_path / "synth"
    first = _dechoi("data", "synth", "--out", str(out), "--sequences", "2", "--workers", "1", "--no-cache")
    assert first.wait(timeout=300) == 0, first.stderr.read().decode()
    before = _snapshot(out)
    assert "dataset_manifest.json" in before
    again = _dechoi("data", "synth", "--out", str(out), "--sequences", "6", "--workers", "1", "--seed", "1",
                    "--overwrite", "--no-cache")
    staged = lambda: any(p.name.startswith(".synth.tmp-") for p in tmp_path.iterdir())  # noqa: E731
    killed = _kill_when(again, lambda: staged() and any((next(tmp_path.glob(".synth.tmp-*"), out)).iterdir()))
    assert killed, "the run ended before it could be killed"
    assert _snapshot(out) == before  # the good dataset is untouched
    assert len(load_split(out, "train") + (load_split(out, "test") if (out / "test_diffusion_manip_seq_joints24.p")
                                            .exists() else [])) == 2
    # the dead run's staging folder is hidden, and the next run into this folder removes it
    from dechoi_ros.data.synthetic.generate import _dead_staging

    assert list(tmp_path.glob(".synth.tmp-*"))
    _dead_staging(tmp_path, "synth")
    assert not list(tmp_path.glob(".synth.*"))


@pytest.mark.slow
def test_kill_during_demo_never_leaves_a_truncated_output(tmp_path):
    from dechoi_ros.synthesis.interaction import Interaction

    ckpt = write_tiny_checkpoints(tmp_path / "ckpt")
    out = tmp_path / "out"
    args = ["demo", "--checkpoints", str(ckpt), "--out", str(out), "--sampler", "ddim", "--steps", "2",
            "--formats", "npz", "glb", "--quiet"]
    proc = _dechoi(*args)
    killed = _kill_when(proc, lambda: out.is_dir() and any(".tmp-" in p.name for p in out.iterdir()))
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    if killed:  # killed while its files were being written: none is there under its real name yet
        assert names == [] and any(p.name.startswith(".") and ".tmp-" in p.name for p in out.iterdir())
    else:  # (a fast machine finished first) then the files are whole
        assert names == ["interaction.glb", "interaction.npz"]
        assert Interaction.load(out / "interaction.npz").num_frames == 120


TRAIN = """
import sys
sys.path.insert(0, {test!r})
from gen_fixtures import random_text_bank, window_tensors
from dechoi_ros.training.config import TrainConfig
from dechoi_ros.training.trainer import Trainer
data, lo, hi = window_tensors(8, frames=16)
cfg = TrainConfig(kind="tg", out_dir={out!r}, width=16, layers=1, heads=2, batch_size=4, log_every=1, val_every=0,
                  ckpt_every_steps=1, ckpt_every_minutes=0, max_steps=10**6, dropout=0.0)
Trainer(cfg, data, data, random_text_bank(), lo, hi).train(resume=True, progress=False)
"""


def test_kill_during_training_resumes_from_a_whole_checkpoint(tmp_path):
    import json

    import torch

    out = tmp_path / "run"
    code = TRAIN.format(test=str(REPO / "test"), out=str(out))
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env=_env(), stderr=subprocess.PIPE)

    def far_enough() -> bool:
        log = out / "log.jsonl"
        return log.is_file() and log.read_text().count("\n") >= 3

    assert _kill_when(proc, far_enough), proc.stderr.read().decode()
    last = torch.load(out / "last.pt", weights_only=True)  # whole: written to a temporary, then renamed
    assert last["step"] >= 2
    assert (out / ".dechoi.lock").exists()  # the dead run's lock is left behind...
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env=_env(), stderr=subprocess.PIPE)
    assert _kill_when(proc, lambda: (out / "log.jsonl").read_text().count("\n") >= last["step"] + 4)  # ...and taken over
    steps = [json.loads(line)["step"] for line in (out / "log.jsonl").read_text().splitlines() if line.endswith("}")]
    assert len(steps) == len(set(steps)) and steps == sorted(steps)  # no step logged twice after the resume
    assert np.all(np.diff(steps) == 1)
