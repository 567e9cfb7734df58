"""The FullBodyManipulation loader on a small file it writes, and its errors."""
import json

import numpy as np
import pytest
import trimesh

from dechoi_ros.data import fbm_loader
from dechoi_ros.data.records import object_vertices, validate_record
from dechoi_ros.errors import DataFileError


def _record(name="sub3_largebox_000", T=5, seed=0):
    rng = np.random.default_rng(seed)
    return {
        "seq_name": name, "betas": rng.normal(size=(1, 16)), "gender": "male",
        "trans": rng.normal(size=(T, 3)), "root_orient": rng.normal(size=(T, 3)) * 0.1,
        "pose_body": rng.normal(size=(T, 63)) * 0.1, "rest_offsets": rng.normal(size=(24, 3)) * 0.1,
        "trans2joint": rng.normal(size=3), "obj_trans": rng.normal(size=(T, 3, 1)),
        "obj_rot": np.repeat(np.eye(3)[None], T, 0), "obj_scale": np.ones(T),
        "obj_com_pos": rng.normal(size=(T, 3)),
    }


def test_write_then_read_round_trip(tmp_path):
    recs = [_record("sub3_largebox_000"), _record("sub16_trashcan_001", T=7, seed=1),
            _record("sub2_vacuum_000", seed=2)]
    recs[0]["text"] = "Lift the large box, move it, and put it down."
    fbm_loader.write_dataset(tmp_path, recs, {"largebox": trimesh.creation.box((0.6, 0.5, 0.5))})
    # The real release keeps instructions only in the json files: drop the key from one record.
    (tmp_path / fbm_loader.TEXT_DIR / "sub16_trashcan_001.json").write_text(
        json.dumps({"sub16_trashcan_001": "Kick the trashcan."}))
    train = fbm_loader.load_split(tmp_path, "train")
    test = fbm_loader.load_split(tmp_path, "test")
    assert [r["seq_name"] for r in train] == ["sub3_largebox_000"]  # vacuum skipped
    assert [r["seq_name"] for r in test] == ["sub16_trashcan_001"]
    assert train[0]["text"].startswith("Lift the large box")
    assert test[0]["text"] == "Kick the trashcan."
    assert train[0]["obj_name"] == "largebox"
    np.testing.assert_allclose(train[0]["pose_body"], recs[0]["pose_body"], atol=1e-6)
    assert train[0]["obj_trans"].shape == (5, 3, 1)
    assert "obj_com_pos" in train[0]  # extra keys of the real files are kept
    mesh = fbm_loader.load_object_mesh(tmp_path, train[0])
    assert len(mesh.vertices) == 8


def test_object_vertices_formula():
    rec = validate_record(_record(T=3))
    rec["obj_scale"] = np.array([1.0, 2.0, 0.5])
    angle = 0.7
    R = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    rec["obj_rot"] = np.repeat(R[None], 3, 0)
    v = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    out = object_vertices(rec, v)
    expected = rec["obj_scale"][1] * (R @ v[0]) + rec["obj_trans"][1, :, 0]
    np.testing.assert_allclose(out[1, 0], expected)


def test_corrupt_file_raises_one_line(tmp_path):
    (tmp_path / fbm_loader.SPLIT_FILES["train"]).write_bytes(b"not a joblib file at all")
    with pytest.raises(DataFileError) as err:
        fbm_loader.load_split(tmp_path, "train")
    assert "train_diffusion_manip_seq_joints24.p" in str(err.value)
    assert "\n" not in str(err.value)


def test_missing_file_and_bad_key(tmp_path):
    with pytest.raises(DataFileError, match="not found"):
        fbm_loader.load_split(tmp_path, "test")
    bad = _record()
    bad["pose_body"] = bad["pose_body"][:, :60]
    with pytest.raises(DataFileError, match="pose_body"):
        validate_record(bad, "file.p")
    nan = _record()
    nan["trans"][2, 1] = np.nan
    with pytest.raises(DataFileError, match="non-finite"):
        validate_record(nan, "file.p")
    missing = _record()
    del missing["obj_rot"]
    with pytest.raises(DataFileError, match="obj_rot"):
        validate_record(missing, "file.p")


def test_missing_mesh_raises(tmp_path):
    with pytest.raises(DataFileError, match="captured_objects"):
        fbm_loader.load_object_mesh(tmp_path, "largebox")
