"""Canonical frame, the 216-d features and their inverse, normalisation."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dechoi_ros.body.kinematics import forward_kinematics
from dechoi_ros.body.rotations import axis_angle_to_matrix, heading_angle, yaw_rotation
from dechoi_ros.data import canonical
from dechoi_ros.data.features import canonicalize_motion, features_to_motion, motion_to_features
from dechoi_ros.data.layout import FEATURE_DIM, POSITION_CHANNELS
from dechoi_ros.data.normalization import Normalizer
from dechoi_ros.data.synthetic.ik import body_rotation


def _motion(seed: int, T: int = 12) -> tuple[dict, np.ndarray]:
    rng = np.random.default_rng(seed)
    offsets = rng.normal(size=(24, 3)) * 0.15
    local = axis_angle_to_matrix(rng.normal(size=(T, 24, 3)) * 0.4)
    local[:, 0] = body_rotation(rng.uniform(-np.pi, np.pi, size=T)) @ local[:, 0]
    root = rng.normal(size=(T, 3)) + np.array([0, 0, 1.0])
    joints, rots = forward_kinematics(local, root, offsets)
    rots[:, 22:] = rots[:, [20, 21]]  # the finger bases carry the wrists' rotation
    obj_rot = axis_angle_to_matrix(rng.normal(size=(T, 3)))
    motion = {"joints": joints, "global_rot": rots, "obj_rot": obj_rot, "obj_trans": rng.normal(size=(T, 3)),
              "obj_scale": np.ones(T), "obj_centroid": rng.normal(size=(T, 3))}
    return motion, offsets


def _rotate_world(motion: dict, yaw: float, shift: np.ndarray) -> dict:
    Rz = yaw_rotation(np.float64(yaw))
    out = dict(motion)
    for key in ("joints", "obj_trans", "obj_centroid"):
        out[key] = motion[key] @ Rz.T + shift
    out["global_rot"] = Rz @ motion["global_rot"]
    out["obj_rot"] = Rz @ motion["obj_rot"]
    return out


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.floats(-np.pi, np.pi), st.floats(-5, 5), st.floats(-5, 5))
def test_canonical_frame_properties(seed, yaw, dx, dy):
    motion, _ = _motion(seed)
    canon, _, _ = canonicalize_motion(motion)
    np.testing.assert_allclose(canon["joints"][0, 0, :2], 0.0, atol=1e-9)
    assert abs(float(heading_angle(canon["global_rot"][0, 0])) - canonical.CANONICAL_HEADING) < 1e-6
    np.testing.assert_allclose(canon["joints"][..., 2], motion["joints"][..., 2], atol=1e-9)  # z untouched
    moved, _, _ = canonicalize_motion(_rotate_world(motion, yaw, np.array([dx, dy, 0.0])))
    np.testing.assert_allclose(moved["joints"], canon["joints"], atol=1e-6)
    np.testing.assert_allclose(moved["global_rot"], canon["global_rot"], atol=1e-6)
    np.testing.assert_allclose(moved["obj_centroid"], canon["obj_centroid"], atol=1e-6)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000))
def test_canonical_inverse(seed):
    motion, _ = _motion(seed)
    yaw, offset = canonical.canonical_transform(motion["joints"][0, 0], motion["global_rot"][0, 0])
    pts = canonical.apply_to_points(motion["joints"], yaw, offset)
    np.testing.assert_allclose(canonical.invert_points(pts, yaw, offset), motion["joints"], atol=1e-9)
    rots = canonical.apply_to_rotations(motion["global_rot"], yaw)
    np.testing.assert_allclose(canonical.invert_rotations(rots, yaw), motion["global_rot"], atol=1e-9)


def test_feature_round_trip():
    motion, offsets = _motion(3)
    canon, _, _ = canonicalize_motion(motion)
    feats = motion_to_features(canon)
    assert feats.shape == (12, FEATURE_DIM)
    np.testing.assert_allclose(feats[0, 3:12], np.eye(3).reshape(-1), atol=1e-6)  # R_0 R_0^T
    back = features_to_motion(feats, rest_offsets=offsets, trans2joint=np.array([0.1, 0.2, 0.3]),
                              obj_rot0=canon["obj_rot"][0])
    np.testing.assert_allclose(back["global_rot"], canon["global_rot"], atol=1e-5)
    np.testing.assert_allclose(back["fk_joints"], canon["joints"], atol=1e-4)  # FK of decoded poses
    np.testing.assert_allclose(back["obj_rot"], canon["obj_rot"], atol=1e-5)
    np.testing.assert_allclose(back["trans"], canon["joints"][:, 0] + [0.1, 0.2, 0.3], atol=1e-5)
    again = motion_to_features({**canon, "joints": back["joints"], "global_rot": back["global_rot"],
                                "obj_rot": back["obj_rot"], "obj_centroid": back["obj_centroid"]})
    np.testing.assert_allclose(again, feats, atol=1e-5)


def test_normalization_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    feats = rng.normal(size=(6, 20, FEATURE_DIM)) * 3
    norm = Normalizer.fit(feats)
    out = norm.normalize(feats)
    pos = out[..., list(POSITION_CHANNELS)]
    assert pos.min() >= -1 - 1e-9 and pos.max() <= 1 + 1e-9
    assert np.isclose(pos.min(), -1) and np.isclose(pos.max(), 1)
    rot_ch = [c for c in range(FEATURE_DIM) if c not in POSITION_CHANNELS]
    np.testing.assert_array_equal(out[..., rot_ch], feats[..., rot_ch])
    loaded = Normalizer.load(norm.save(tmp_path))
    np.testing.assert_allclose(loaded.denormalize(loaded.normalize(feats)), feats, atol=1e-9)
    import torch

    t = torch.from_numpy(feats.astype(np.float32))
    np.testing.assert_allclose(loaded.normalize(t).numpy(), out, atol=1e-4)
