"""Forward kinematics: round trips, rest pose, agreement with a per-joint reference."""
import numpy as np
import torch
from hypothesis import given, settings, strategies as st

from dechoi_ros.body import kinematics as kin
from dechoi_ros.body import rotations as rot
from dechoi_ros.body.skeleton import NUM_JOINTS, PARENTS


def _rest_offsets(rng: np.random.Generator) -> np.ndarray:
    offsets = rng.normal(scale=0.15, size=(NUM_JOINTS, 3))
    offsets[0] = [0.0, 0.9, 0.0]
    return offsets


def _rest_positions(offsets: np.ndarray) -> np.ndarray:
    pos = np.zeros_like(offsets)
    pos[0] = offsets[0]
    for i in range(1, NUM_JOINTS):
        pos[i] = pos[PARENTS[i]] + offsets[i]
    return pos


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([22, 24]))
def test_fk_then_global_to_local_recovers_local(seed, num):
    rng = np.random.default_rng(seed)
    local = rot.axis_angle_to_matrix(rng.normal(scale=1.0, size=(3, num, 3)))
    pos, glob = kin.forward_kinematics(local, rng.normal(size=(3, 3)), _rest_offsets(rng))
    assert pos.shape == (3, 24, 3) and glob.shape == (3, 24, 3, 3)
    back = kin.global_to_local_rotations(glob)
    np.testing.assert_allclose(back[:, :num], local, atol=1e-10)
    if num == 22:  # the finger bases were padded with the identity: same rotation as the wrists
        np.testing.assert_allclose(glob[:, 22], glob[:, 20], atol=1e-12)
        np.testing.assert_allclose(back[:, 22:], np.broadcast_to(np.eye(3), (3, 2, 3, 3)), atol=1e-10)


def test_fk_of_zero_pose_is_rest_skeleton():
    rng = np.random.default_rng(3)
    offsets = _rest_offsets(rng)
    rest = _rest_positions(offsets)
    local = np.broadcast_to(np.eye(3), (22, 3, 3)).copy()
    pos, glob = kin.forward_kinematics(local, rest[0], offsets)
    np.testing.assert_allclose(pos, rest, atol=1e-12)
    np.testing.assert_allclose(glob, np.broadcast_to(np.eye(3), (24, 3, 3)), atol=1e-12)


def test_fk_preserves_bone_lengths_and_rigid_root_motion():
    rng = np.random.default_rng(4)
    offsets = _rest_offsets(rng)
    local = rot.axis_angle_to_matrix(rng.normal(size=(10, 24, 3)))
    root = rng.normal(size=(10, 3))
    pos, _ = kin.forward_kinematics(local, root, offsets)
    bones = np.linalg.norm(pos[:, 1:] - pos[:, list(PARENTS[1:])], axis=-1)
    np.testing.assert_allclose(bones, np.broadcast_to(np.linalg.norm(offsets[1:], axis=-1), bones.shape), atol=1e-10)
    np.testing.assert_allclose(pos[:, 0], root)
    # Rotating the root by Q and moving it rotates the whole body about the pelvis.
    Q = rot.axis_angle_to_matrix(np.array([0.1, 1.2, -0.4]))
    local2 = local.copy()
    local2[:, 0] = Q @ local[:, 0]
    pos2, _ = kin.forward_kinematics(local2, root, offsets)
    np.testing.assert_allclose(pos2 - root[:, None], (pos - root[:, None]) @ Q.T, atol=1e-10)


def test_smplx_params_to_local_and_back():
    rng = np.random.default_rng(5)
    root_orient, pose_body = rng.normal(scale=0.5, size=(7, 3)), rng.normal(scale=0.5, size=(7, 63))
    local = kin.smplx_params_to_local(root_orient, pose_body)
    assert local.shape == (7, 22, 3, 3)
    np.testing.assert_allclose(local[:, 0], rot.axis_angle_to_matrix(root_orient))
    np.testing.assert_allclose(local[:, 5], rot.axis_angle_to_matrix(pose_body[:, 12:15]))
    r2, p2 = kin.local_to_smplx_params(local)
    np.testing.assert_allclose(r2, root_orient, atol=1e-8)
    np.testing.assert_allclose(p2, pose_body, atol=1e-8)


def test_fk_is_differentiable_and_batched_offsets():
    rng = np.random.default_rng(6)
    offsets = torch.tensor(np.stack([_rest_offsets(rng), _rest_offsets(rng)]), requires_grad=True)
    aa = torch.tensor(rng.normal(size=(2, 22, 3)), requires_grad=True)
    pos, _ = kin.forward_kinematics(rot.axis_angle_to_matrix(aa), torch.zeros(2, 3, dtype=torch.float64), offsets)
    pos[:, 23].sum().backward()
    assert torch.isfinite(aa.grad).all() and aa.grad[:, 21].abs().sum() > 0  # right wrist moves the right hand
    assert aa.grad[:, 20].abs().sum() == 0  # the left wrist does not
    assert offsets.grad[:, 23].abs().sum() > 0
