"""The synthetic generator: physical checks pass on a generated set and fail on broken ones,
determinism, FK consistency, FBM-format round trip, window cache and Dataset items."""
import numpy as np
import pytest

from dechoi_ros.data.synthetic.checks import check_sequence, record_joints
from dechoi_ros.data.synthetic.compose import generate_sequence, object_mesh
from dechoi_ros.data.synthetic.families import FAMILY_NAMES
from dechoi_ros.data.synthetic.generate import generate_checked, generate_records, sample_specs, synthesize_dataset
from dechoi_ros.data.synthetic.subjects import subject_body

SUBJECTS = (2, 16)


@pytest.fixture(scope="module")
def small_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    report = synthesize_dataset(out, len(FAMILY_NAMES) + 1, seed=3, workers=1, progress=False,
                                families=FAMILY_NAMES, subjects=SUBJECTS)
    return out, report


def _records(small_set):
    from dechoi_ros.data.fbm_loader import load_split

    out, _ = small_set
    return load_split(out, "train") + load_split(out, "test")


def test_generated_set_covers_families_and_passes_checks(small_set):
    from dechoi_ros.data.fbm_loader import load_object_mesh

    out, report = small_set
    records = _records(small_set)
    assert len(records) == report["written"] >= len(FAMILY_NAMES) - 1  # at most one dropped
    assert len({r["family"] for r in records}) >= len(FAMILY_NAMES) - 1
    for rec in records:
        T = len(rec["trans"])
        assert 120 <= T <= 360
        body = subject_body(int(rec["seq_name"].split("_")[0][3:]))
        res = check_sequence(rec, load_object_mesh(out, rec), foot_heights=(body.ankle_height, body.toe_height))
        assert res.ok, (rec["seq_name"], res.failures)
        # feet slide a little (mocap-like), not zero by construction, and hands touch in contact frames
        assert 0.001 < res.metrics["foot_skate"] < 0.06
        if rec["family"] != "kick":
            assert rec["contact"].any()


def test_fk_of_stored_params_reproduces_generated_joints():
    spec = sample_specs(1, seed=9, families=("lift_move_put",), subjects=SUBJECTS)[0]
    gen = generate_sequence(spec)
    joints, _ = record_joints(gen.record)
    assert np.abs(joints - gen.joints).max() < 1e-3
    # the body model itself agrees with our FK (joint 0 = pelvis = trans - trans2joint)
    from dechoi_ros.body.body_model import BodyModel

    rec = gen.record
    out = BodyModel.load().forward(rec["betas"][0], rec["root_orient"][:5], rec["pose_body"][:5],
                                   rec["trans"][:5], return_vertices=False)
    assert np.abs(np.asarray(out.joints) - gen.joints[:5]).max() < 2e-3


def test_deterministic_by_seed_and_workers():
    specs = sample_specs(2, seed=4, families=("push", "kick"), subjects=SUBJECTS)
    a = generate_sequence(specs[0]).record
    b = generate_sequence(specs[0]).record
    for key in ("trans", "root_orient", "pose_body", "obj_trans", "obj_rot"):
        np.testing.assert_array_equal(a[key], b[key])
    serial = generate_records(specs, workers=1, progress=False)
    parallel = generate_records(specs, workers=2, progress=False)
    assert any(r["record"] is not None for r in serial)
    for s, p in zip(serial, parallel):
        assert s["attempts"] == p["attempts"]
        if s["record"] is not None:
            np.testing.assert_array_equal(s["record"]["pose_body"], p["record"]["pose_body"])
    other = generate_sequence(sample_specs(1, seed=5, families=("push",), subjects=SUBJECTS)[0]).record
    assert other["trans"].shape != a["trans"].shape or not np.allclose(other["trans"], a["trans"])


@pytest.fixture(scope="module")
def good():
    spec = sample_specs(1, seed=1, families=("lift_move_put",), subjects=SUBJECTS)[0]
    res = generate_checked(spec)
    assert res["record"] is not None, res["failures"]
    body = subject_body(spec.subject)
    return res["record"], object_mesh(spec), (body.ankle_height, body.toe_height)


def _failures(record, mesh, feet):
    return " ".join(check_sequence(record, mesh, foot_heights=feet).failures)


def test_checks_fail_on_floating_object(good):
    rec, mesh, feet = good
    bad = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in rec.items()}
    free = ~bad["contact"]
    bad["obj_trans"][free, 2] += 0.3
    assert "object_float" in _failures(bad, mesh, feet)
    below = {**bad, "obj_trans": rec["obj_trans"] - np.array([0, 0, 0.2])[:, None]}
    assert "object_below" in _failures(below, mesh, feet)


def test_checks_fail_on_sliding_feet(good):
    rec, mesh, feet = good
    T = len(rec["trans"])
    drift = np.zeros((T, 3))
    drift[:, 0] = np.linspace(0, 0.6 * T / 30, T)  # the whole body glides at 0.6 m/s
    bad = {**rec, "trans": rec["trans"] + drift}
    assert "foot_skate" in _failures(bad, mesh, feet)
    hover = {**rec, "trans": rec["trans"] + np.array([0, 0, 0.1])}
    assert "foot_hover" in _failures(hover, mesh, feet)
    sunk = {**rec, "trans": rec["trans"] - np.array([0, 0, 0.2])}
    assert "body_below" in _failures(sunk, mesh, feet)


def test_checks_fail_on_hands_off_the_object(good):
    rec, mesh, feet = good
    obj = rec["obj_trans"].copy()
    obj[:, 1] += 0.4  # the object sits 40 cm beside the hands
    assert "hand_distance" in _failures({**rec, "obj_trans": obj}, mesh, feet)


def test_checks_fail_on_popping_and_penetration(good):
    rec, mesh, feet = good
    pose = rec["pose_body"].copy()
    pose[60, 15 * 3:15 * 3 + 3] += 1.5  # one-frame jump of the left shoulder
    assert "acceleration" in _failures({**rec, "pose_body": pose}, mesh, feet)
    joints, _ = record_joints(rec)
    obj = rec["obj_trans"].copy()
    obj[:, :2, 0] = joints[:, 0, :2]  # the object stands where the pelvis is
    assert "penetration" in _failures({**rec, "obj_trans": obj}, mesh, feet)


def test_window_cache_and_dataset_items(small_set):
    import torch

    from dechoi_ros.data.dataset import WindowDataset, build_all_caches
    from dechoi_ros.data.layout import FEATURE_DIM, WINDOW

    out, _ = small_set
    build_all_caches(out)
    train = WindowDataset(out, "train", "stride")
    item = train[0]
    assert item["features"].shape == (WINDOW, FEATURE_DIM) and item["features"].dtype == torch.float32
    assert item["bps"].shape == (1024, 3)
    assert item["betas"].shape == (16,) and item["rest_offsets"].shape == (24, 3)
    assert item["trans2joint"].shape == (3,) and item["contact"].shape == (WINDOW,)
    assert isinstance(item["text"], str) and item["text"]
    feats = train.features.numpy()[..., list(__import__("dechoi_ros.data.layout", fromlist=["x"]).POSITION_CHANNELS)]
    assert feats.min() >= -1.0001 and feats.max() <= 1.0001
    # canonical frame: first root at the origin (normalised back), facing +y
    raw = train.stats.denormalize(item["features"].numpy())
    assert np.abs(raw[0, 12:14]).max() < 1e-4
    first = WindowDataset(out, "test", "first", stats=train.stats)
    assert len(first) == len({s for s in first.cache["seq_name"]})
