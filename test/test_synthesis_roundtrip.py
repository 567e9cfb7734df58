"""The inverse half of synthesize(): window features -> world-frame Interaction recovers the motion exactly."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dechoi_ros.data.features import record_motion, window_sample
from dechoi_ros.objects.catalog import make_object
from dechoi_ros.synthesis.api import _to_interaction
from dechoi_ros.synthesis.body import skeleton
from dechoi_ros.synthesis.request import SynthesisRequest, facing_orientation


def random_record(frames: int = 120, seed: int = 0) -> dict:
    """A smooth random motion of the mannequin turning and walking while a box slides and turns."""
    rng = np.random.default_rng(seed)
    betas = rng.normal(size=16) * 0.5
    rest_offsets, trans2joint = skeleton(betas)
    s = np.linspace(0, 1, frames)[:, None]
    facing = Rotation.from_rotvec(facing_orientation(rng.uniform(-180, 180)))
    turn = Rotation.from_euler("z", 1.2 * s)
    root = turn * facing
    pose = (rng.normal(size=(1, 63)) * 0.3) * np.sin(3 * s)
    trans = np.array([0.5, -0.3, 0.9]) + s * [1.0, 0.6, -0.1]
    obj_rot = Rotation.from_euler("z", 0.3 + 0.8 * s).as_matrix()
    obj_trans = (np.array([1.5, 0.2, 0.0]) + s * [0.7, 0.4, 0.3])[..., None]
    return {"seq_name": "sub1_largebox_000", "betas": betas[None], "gender": "neutral", "trans": trans,
            "root_orient": root.as_rotvec(), "pose_body": pose, "rest_offsets": rest_offsets,
            "trans2joint": trans2joint, "obj_trans": obj_trans, "obj_rot": obj_rot, "obj_scale": np.ones(frames),
            "obj_name": "largebox", "text": "Move the box."}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_window_features_map_back_to_the_world_motion(seed):
    record = random_record(seed=seed)
    mesh = make_object("largebox")
    win = window_sample(record, mesh, 0)
    world = record_motion(record, mesh.vertices)
    feats = win["features"].astype(np.float64)
    paths = np.concatenate([feats[:, 0:3], feats[:, 12:15]], axis=1)
    req = SynthesisRequest("Move the box.", "largebox", world["obj_centroid"][-1, :2], max_goal_distance=10.0)
    item = _to_interaction(req, mesh, feats, paths, win["yaw"], win["offset"], win["obj_rot0"], record,
                           world["obj_centroid"][-1])
    assert np.allclose(item.joints, world["joints"], atol=1e-4)
    assert np.allclose(item.object_centroids(), world["obj_centroid"], atol=1e-4)
    assert np.allclose(item.obj_rot, world["obj_rot"], atol=1e-4)
    assert np.allclose(item.obj_trans, record["obj_trans"][..., 0], atol=1e-4)
    assert np.allclose(item.trans, record["trans"], atol=1e-4)
    for got, want in ((item.root_orient, record["root_orient"]), (item.pose_body, record["pose_body"])):
        err = Rotation.from_rotvec(got.reshape(-1, 3)).inv() * Rotation.from_rotvec(want.reshape(-1, 3))
        assert err.magnitude().max() < 1e-3
    assert np.allclose(item.tg_root_path, world["joints"][:, 0], atol=1e-4)
    assert item.metadata["fk_joint_gap_cm"] < 0.01
