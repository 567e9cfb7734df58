"""Bad input across the `dechoi` verbs and the public API: exit code 2, one line on stderr, no traceback,
and nothing changed on disk (README: "Bad input ... gives one line on stderr and exit code 2")."""
from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dechoi_ros.cli import main
from dechoi_ros.errors import DechoiError
from dechoi_ros.synthesis.request import SynthesisRequest
from synthesis_tiny import write_tiny_checkpoints

GOOD = ["--instruction", "Lift the box.", "--object", "largebox", "--goal", "1.5", "0.5"]


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    return write_tiny_checkpoints(tmp_path_factory.mktemp("ckpt"))


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` with its content hash (what 'nothing changed on disk' compares)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def one_line_error(capsys, argv: list[str], where: Path | None = None, match: str | None = None) -> str:
    before = snapshot(where) if where is not None else None
    code = _run(argv)
    err = capsys.readouterr().err
    assert code == 2, (argv, code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, (argv, err)
    assert "Traceback" not in err and "\x1b" not in err
    if match is not None:
        assert match in lines[0], (argv, lines[0])
    if where is not None:
        assert snapshot(where) == before, argv
    return lines[0]


def _run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exit_:  # argparse's usage errors
        return int(exit_.code or 0)


# ------------------------------------------------------------------------------------------------ demo
@pytest.mark.parametrize("extra, match", [
    (["--goal", "1.5", "0.5", "1e9"], "goal z"),
    (["--goal", "1.5", "0.5", "-0.5"], "goal z"),
    (["--goal", "1.5", "0.5", "0.01"], "below the floor"),
    (["--goal", "nan", "0.5"], "finite"),
    (["--goal", "9", "9"], "out of reach"),
    (["--human-position", "100", "0"], "person starts"),
    (["--object-position", "1.2", "0", "5"], "lowest point"),
    (["--steps", "0"], "--steps"),
    (["--steps", "ten"], "--steps"),
    (["--seed", str(2**32)], "--seed"),
    (["--seed", str(2**63)], "--seed"),
    (["--seed", "-1"], "--seed"),
    (["--num-samples", "0"], "--num-samples"),
    (["--num-samples", "100000"], "--num-samples"),
    (["--gif-step", "0"], "--gif-step"),
    (["--name", "../escape"], "--name"),
    (["--name", "/tmp/abs"], "--name"),
    (["--instruction", ""], "empty"),
    (["--instruction", "Lift \x1b[2J the box"], "control characters"),
    (["--instruction", "Lift the box \udcff"], "UTF-8"),
    (["--instruction", "x" * 5000], "characters"),
    (["--object", "no_such_thing"], "unknown object"),
    (["--facing", "inf"], "--facing"),
])
def test_demo_bad_values_are_one_line_and_write_nothing(checkpoints, tmp_path, capsys, extra, match):
    out = tmp_path / "out"
    one_line_error(capsys, ["demo", *GOOD, "--checkpoints", str(checkpoints), "--out", str(out), "--quiet", *extra],
                   tmp_path, match)
    assert not out.exists()


def test_user_mesh_far_from_its_origin_is_refused(checkpoints, tmp_path, capsys):
    import trimesh

    mesh = trimesh.creation.box((0.4, 0.4, 0.4))
    mesh.apply_translation([50.0, 0.0, 0.2])
    path = tmp_path / "far.obj"
    mesh.export(path)
    line = one_line_error(capsys, ["demo", *GOOD[:2], "--object", str(path), "--goal", "1.5", "0.5",
                                   "--checkpoints", str(checkpoints), "--out", str(tmp_path / "o")], tmp_path)
    assert "person starts" in line or "out of reach" in line


def test_output_that_cannot_be_written_is_refused_before_synthesis(checkpoints, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    one_line_error(capsys, ["demo", *GOOD, "--checkpoints", str(checkpoints), "--out", str(blocker)], tmp_path,
                   "is a file")
    one_line_error(capsys, ["demo", *GOOD, "--checkpoints", str(checkpoints), "--out", str(blocker / "sub")],
                   tmp_path, "cannot create folder")


def test_demo_goal_error_is_measured_on_the_generated_motion(checkpoints, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["demo", *GOOD, "--checkpoints", str(checkpoints), "--out", str(out), "--sampler", "ddim",
                 "--steps", "2", "--formats", "npz", "--quiet"]) == 0
    printed = capsys.readouterr().out
    from dechoi_ros.synthesis.interaction import Interaction

    item = Interaction.load(out / "interaction.npz")
    c = item.object_centroids()
    expected = 100 * np.linalg.norm(c[-2] - np.asarray(item.metadata["goal_centroid"]))
    assert f"object {expected:.1f} cm from the goal one frame before the end" in printed
    assert abs(item.metadata["goal_error_cm"] - expected) < 1e-6
    assert sorted(p.name for p in out.iterdir()) == ["interaction.npz"]  # no temporaries, no lock left


# ------------------------------------------------------------------------------------------- synthesize
@pytest.mark.parametrize("body, match", [
    ("human: 7\n", "human"),
    ("steps: ten\n", "steps"),
    ("seed: 9223372036854775808\n", "seed"),
    ("seed: 4294967296\n", "seed"),
    ("num_samples: 1000000\n", "num_samples"),
    ("max_goal_distance: .nan\n", "max_goal_distance"),
    ("max_goal_distance: .inf\n", "max_goal_distance"),
    ("max_goal_distance: 50\n", "max_goal_distance"),
    ("check_start: false\n", "check_start"),
    ("human: {facing_deg: .nan}\n", "facing_deg"),
    ("human: {facing_deg: north}\n", "facing_deg"),
    ("human: {betas: [a, b]}\n", "betas"),
    ("object_pose: [1, 2]\n", "object_pose"),
    ("object_pose: {position: [1.2, 0, 5]}\n", "lowest point"),
    ("guidance: {iterations: 100000}\n", "iterations"),
    ("guidance: {iterations: 2.5}\n", "iterations"),
    ("guidance: [1, 2]\n", "guidance"),
    ("sampler: [dpm]\n", "sampler"),
    ("goal: [1.5, 0.5, .nan]\n", "goal"),
])
def test_request_file_values_of_the_wrong_type_or_range(checkpoints, tmp_path, capsys, body, match):
    req = tmp_path / "r.yaml"
    req.write_text("instruction: Push the box.\nobject: smallbox\n" + ("" if body.startswith("goal") else
                                                                       "goal: [1.0, 0.3]\n") + body)
    one_line_error(capsys, ["synthesize", "--request", str(req), "--checkpoints", str(checkpoints),
                            "--out", str(tmp_path / "o")], tmp_path, match)


def test_request_files_that_are_not_requests(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"instruction: \xff\xfe broken\nobject: largebox\ngoal: [1, 0]\n")
    one_line_error(capsys, ["synthesize", "--request", str(bad), "--out", str(tmp_path / "o")], tmp_path)
    bad.write_text("- just\n- a list\n")
    one_line_error(capsys, ["synthesize", "--request", str(bad), "--out", str(tmp_path / "o")], tmp_path, "mapping")
    bad.write_text("{instruction: x, object: largebox, goal: [1, 0], 3: 4}\n")
    one_line_error(capsys, ["synthesize", "--request", str(bad), "--out", str(tmp_path / "o")], tmp_path, "unknown")


VALUES = st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70), st.floats(allow_nan=True),
                   st.text(max_size=8), st.lists(st.floats(allow_nan=True), max_size=4),
                   st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))


@settings(max_examples=150, suppress_health_check=[HealthCheck.too_slow])
@given(field=st.sampled_from(["instruction", "object", "goal", "human", "object_pose", "sampler", "steps",
                              "seed", "num_samples", "max_goal_distance", "guidance"]), value=VALUES)
def test_any_request_value_is_accepted_or_one_dechoi_error(field, value):
    data = {"instruction": "Lift the box.", "object": "largebox", "goal": [1.5, 0.5], field: value}
    try:
        req = SynthesisRequest.from_dict(data)
    except DechoiError as err:
        assert "\n" not in str(err)
        return
    assert isinstance(req.seed, int) and 0 <= req.seed < 2**32 and 1 <= req.num_samples <= 64
    assert math.isfinite(req.max_goal_distance) and 0 < req.max_goal_distance <= 2.3
    assert np.all(np.isfinite(req.goal)) and (req.goal.shape == (2,) or 0 <= req.goal[2] <= 2.0)


# ------------------------------------------------------------------------------------------------- data
@pytest.mark.parametrize("argv, match", [
    (["data", "synth", "--sequences", "0"], "--sequences"),
    (["data", "synth", "--sequences", "1000000000"], "--sequences"),
    (["data", "synth", "--workers", "0"], "--workers"),
    (["data", "synth", "--workers", "100000"], "--workers"),
    (["data", "synth", "--seed", "-3"], "--seed"),
    (["data", "render", "DIR", "--frames", "0"], "--frames"),
    (["data", "render", "DIR", "--frames", "100000"], "--frames"),
    (["data", "render", "DIR", "--count", "0"], "--count"),
    (["data", "cache", "DIR/nope"], "no such"),
    (["data", "stats", "DIR"], "found"),
])
def test_data_bad_options(tmp_path, capsys, argv, match):
    argv = [a.replace("DIR", str(tmp_path)) for a in argv]
    if argv[1] == "synth":
        argv += ["--out", str(tmp_path / "synth")]
    elif argv[1] == "render":
        argv += ["--out", str(tmp_path / "x.png")]
    one_line_error(capsys, argv, tmp_path, match)


def test_data_synth_refuses_to_replace_a_folder_without_overwrite(tmp_path, capsys):
    out = tmp_path / "synth"
    out.mkdir()
    (out / "train_diffusion_manip_seq_joints24.p").write_bytes(b"precious")
    one_line_error(capsys, ["data", "synth", "--out", str(out), "--sequences", "2"], tmp_path, "--overwrite")
    (tmp_path / "afile").write_text("x")
    one_line_error(capsys, ["data", "synth", "--out", str(tmp_path / "afile"), "--sequences", "2"], tmp_path,
                   "is a file")


def test_truncated_and_malformed_data_files(tmp_path, capsys):
    from dechoi_ros.data.fbm_loader import SPLIT_FILES

    (tmp_path / SPLIT_FILES["train"]).write_bytes(b"\x80\x04\x95 truncated pickle")
    one_line_error(capsys, ["data", "stats", str(tmp_path)], tmp_path, "joblib")
    one_line_error(capsys, ["data", "cache", str(tmp_path)], tmp_path, "joblib")


def test_a_dataset_that_does_not_match_its_manifest_is_refused(tmp_path):
    from dechoi_ros.data import fbm_loader
    from dechoi_ros.errors import DataFileError

    (tmp_path / fbm_loader.SPLIT_FILES["train"]).write_bytes(b"first")
    fbm_loader.write_manifest(tmp_path)
    (tmp_path / fbm_loader.SPLIT_FILES["train"]).write_bytes(b"other")
    with pytest.raises(DataFileError, match="manifest"):
        fbm_loader.load_split(tmp_path, "train")


def test_truncated_window_cache_and_interaction_are_errors(tmp_path):
    from dechoi_ros.data.dataset import _read_cache
    from dechoi_ros.errors import DataFileError
    from dechoi_ros.synthesis.interaction import Interaction

    np.savez(tmp_path / "c.npz", a=np.arange(1000))
    data = (tmp_path / "c.npz").read_bytes()
    (tmp_path / "c.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(DataFileError, match="unreadable"):
        _read_cache(tmp_path / "c.npz")
    (tmp_path / "i.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(DechoiError, match="cannot read"):
        Interaction.load(tmp_path / "i.npz")


def test_malformed_sampler_json_is_one_line(checkpoints, tmp_path, capsys):
    import shutil

    ck = tmp_path / "ck"
    shutil.copytree(checkpoints, ck)
    (ck / "sampler.json").write_text("{not json")
    one_line_error(capsys, ["demo", *GOOD, "--checkpoints", str(ck), "--out", str(tmp_path / "o")], tmp_path,
                   "sampler.json")


def test_cache_folder_that_is_a_file(tmp_path, monkeypatch):
    from dechoi_ros import settings as s

    (tmp_path / "cachefile").write_text("x")
    monkeypatch.setenv("DECHOI_CACHE", str(tmp_path / "cachefile"))
    with pytest.raises(DechoiError, match="is a file"):
        s.cache_dir()


def test_missing_instruction_file_is_an_error_not_empty_text(tmp_path):
    from dechoi_ros.data import fbm_loader
    from dechoi_ros.errors import DataFileError
    from test_data_loader import _record

    fbm_loader.write_dataset(tmp_path, [_record("sub3_largebox_000")], {})
    assert not (tmp_path / fbm_loader.TEXT_DIR).exists()  # no "" instruction files are written
    with pytest.raises(DataFileError, match="no instruction"):
        fbm_loader.load_split(tmp_path, "train")


# ------------------------------------------------------------------------------------------------ train
@pytest.mark.parametrize("line, match", [
    ("width: big", "width"), ("lr: -1", "lr"), ("batch_size: 0", "batch_size"), ("heads: 3", "multiple"),
    ("loss_weights: {l1: 1.0, typo: 2.0}", "typo"), ("loss_weights: {l1: .nan}", "l1"),
    ("max_steps: 1.5", "max_steps"), ("num_threads: 0", "num_threads"), ("text_encoder: bert", "text_encoder"),
    ("seed: 99999999999", "seed"),
])
def test_training_configs_with_wrong_types_or_ranges(tmp_path, capsys, line, match):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"kind: tg\nout_dir: {tmp_path / 'run'}\n{line}\n")
    one_line_error(capsys, ["train", "tg", "--config", str(cfg), "--data", str(tmp_path)], tmp_path, match)


@pytest.mark.parametrize("extra, match", [
    (["--threads", "0"], "--threads"), (["--seed", "-1"], "--seed"), (["--max-steps", "-5"], "--max-steps"),
    (["--max-minutes", "nan"], "--max-minutes"), (["--resume", "--overwrite"], "not both"),
])
def test_train_bad_options(tmp_path, capsys, extra, match):
    one_line_error(capsys, ["train", "tg", "--config", "config/train_tg.yaml", "--data", str(tmp_path),
                            "--out", str(tmp_path / "run"), *extra], tmp_path, match)


def test_train_refuses_to_start_over_an_earlier_run(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    for name in ("last.pt", "ema.pt", "log.jsonl"):
        (run / name).write_bytes(b"earlier work")
    one_line_error(capsys, ["train", "tg", "--config", "config/train_tg.yaml", "--data", str(tmp_path),
                            "--out", str(run)], tmp_path, "--overwrite")
    (run / "last.pt").unlink()
    one_line_error(capsys, ["train", "tg", "--config", "config/train_tg.yaml", "--data", str(tmp_path),
                            "--out", str(run), "--resume"], tmp_path, "no last.pt")


def test_resume_drops_log_records_after_the_checkpoint_and_overwrite_starts_a_clean_log(tmp_path):
    from dechoi_ros.training.config import TrainConfig
    from dechoi_ros.training.trainer import Trainer
    from gen_fixtures import random_text_bank, window_tensors

    data, lo, hi = window_tensors(8, frames=16)
    cfg = dict(kind="tg", out_dir=str(tmp_path / "run"), width=16, layers=1, heads=2, batch_size=4, log_every=1,
               val_every=0, ckpt_every_minutes=0, dropout=0.0)
    Trainer(TrainConfig(**cfg, max_steps=3), data, data, random_text_bank(), lo, hi).train(progress=False)
    log = tmp_path / "run" / "log.jsonl"
    with log.open("a") as fh:  # a crash after step 3's checkpoint: steps 4, 5 logged, then half a line
        fh.write(json.dumps({"step": 4}) + "\n" + json.dumps({"step": 5}) + "\n" + '{"step": 6, "tr')
    with pytest.raises(DechoiError, match="--resume"):
        Trainer(TrainConfig(**cfg, max_steps=5), data, data, random_text_bank(), lo, hi).train(progress=False)
    Trainer(TrainConfig(**cfg, max_steps=5), data, data, random_text_bank(), lo, hi).train(resume=True,
                                                                                           progress=False)
    steps = [json.loads(line)["step"] for line in log.read_text().splitlines()]
    assert steps == [1, 2, 3, 3, 4, 5, 5]  # each step once, the final records of each segment beside it
    Trainer(TrainConfig(**cfg, max_steps=2), data, data, random_text_bank(), lo, hi).train(overwrite=True,
                                                                                           progress=False)
    assert [json.loads(line)["step"] for line in log.read_text().splitlines()] == [1, 2, 2]


# ---------------------------------------------------------------------------------- eval, plan, predictor
@pytest.mark.parametrize("argv, match", [
    (["eval", "table1", "--batch-size", "0"], "--batch-size"),
    (["eval", "table1", "--workers", "0"], "--workers"),
    (["eval", "table1", "--limit", "0"], "--limit"),
    (["eval", "table1", "--steps", "-2"], "--steps"),
    (["eval", "table1", "--seeds", "a,b"], "--seeds"),
    (["eval", "table1", "--seeds", "-1"], "--seeds"),
    (["eval", "table1", "--name", "../x"], "--name"),
    (["eval", "train-evaluator", "--data", "X", "--seed", "-1"], "--seed"),
    (["plan", "scene", "--resolution", "0", "--out", "x.png"], "--resolution"),
    (["plan", "scene", "--margin", "-1", "--out", "x.png"], "--margin"),
    (["plan", "episode", "--counterparts", "-1", "--out", "x.png"], "--counterparts"),
    (["plan", "episode", "--counterparts", "1000", "--out", "x.png"], "--counterparts"),
    (["plan", "bench", "--single", "-1"], "--single"),
    (["plan", "bench", "--single", "0", "--multi", "0"], "nothing"),
    (["plan", "bench", "--name", "../../x"], "--name"),
    (["plan", "long-bench", "--batch", "0"], "--batch"),
    (["plan", "long-bench", "--pace", "0"], "--pace"),
    (["plan", "long-bench", "--steps", "0"], "--steps"),
    (["plan", "long-bench", "--scenarios", "0"], "--scenarios"),
    (["plan", "compare", "--runs", "../a"], "--runs"),
    (["predictor", "eval", "--samples", "0"], "--samples"),
    (["predictor", "eval", "--samples", "10000000"], "--samples"),
    (["predictor", "eval", "--threads", "0"], "--threads"),
    (["predictor", "train", "--epochs", "0"], "--epochs"),
    (["predictor", "train", "--lr", "0"], "--lr"),
    (["predictor", "train", "--batch", "-1"], "--batch"),
    (["predictor", "bench", "--agents", "0"], "--agents"),
    (["predictor", "bench", "--calls", "0"], "--calls"),
    (["predictor", "report", "--scene-seeds", "-1"], "--scene-seeds"),
])
def test_eval_plan_predictor_bad_options(tmp_path, capsys, monkeypatch, argv, match):
    monkeypatch.chdir(tmp_path)
    one_line_error(capsys, argv, tmp_path, match)


@settings(max_examples=40, deadline=None)
@given(value=st.one_of(st.integers(max_value=0), st.integers(min_value=10**7)))
def test_any_out_of_range_size_is_a_usage_error(value):
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = _run(["predictor", "bench", "--agents", str(value)])
    assert code == 2 and len(err.getvalue().strip().splitlines()) == 1
