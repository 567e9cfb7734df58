"""`dechoi demo` and `dechoi synthesize` end to end on a tiny random pipeline (files, messages, exit codes)."""
from __future__ import annotations

import pytest

from dechoi_ros.cli import main
from dechoi_ros.synthesis.interaction import Interaction
from synthesis_tiny import write_tiny_checkpoints

INSTRUCTION = "Lift the box, move the box, and put down the box."


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    return write_tiny_checkpoints(tmp_path_factory.mktemp("ckpt"))


def test_demo_cli_writes_all_files(checkpoints, tmp_path, capsys):
    out = tmp_path / "demo"
    code = main(["demo", "--instruction", INSTRUCTION, "--object", "largebox", "--goal", "1.5", "0.5",
                 "--out", str(out), "--sampler", "ddim", "--steps", "2", "--seed", "0",
                 "--checkpoints", str(checkpoints), "--gif-step", "12", "--quiet"])
    assert code == 0
    for name in ("interaction.npz", "interaction.glb", "interaction.gif", "interaction_contact_sheet.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    printed = capsys.readouterr().out
    assert "wall time" in printed and str(out / "interaction.gif") in printed
    back = Interaction.load(out / "interaction.npz")
    assert back.instruction == INSTRUCTION and back.num_frames == 120
    import imageio.v2 as imageio

    assert len(imageio.mimread(out / "interaction.gif")) == 10


def test_demo_cli_bad_input_and_missing_checkpoint_are_one_line(tmp_path, capsys):
    assert main(["demo", "--goal", "9", "9", "--checkpoints", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "out of reach" in err and len(err.splitlines()) == 1
    assert main(["demo", "--checkpoints", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "no checkpoint shipped" in err and len(err.splitlines()) == 1


def test_synthesize_cli_runs_a_request_file(checkpoints, tmp_path):
    req = tmp_path / "request.yaml"
    req.write_text("instruction: Push the box forward.\nobject: smallbox\ngoal: [1.0, 0.3]\n"
                   "object_pose: {position: [0.9, 0.0]}\nsampler: dpm\nsteps: 2\nnum_samples: 2\n")
    out = tmp_path / "synth"
    assert main(["synthesize", "--request", str(req), "--out", str(out), "--checkpoints", str(checkpoints),
                 "--formats", "npz", "--quiet"]) == 0
    items = [Interaction.load(out / f"interaction_{i:02d}.npz") for i in range(2)]
    assert all(item.obj_name == "smallbox" and item.metadata["sampler"] == "dpm" for item in items)
