"""Interaction records: npz round trip, object placement, contact and the GLB scene."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from dechoi_ros.errors import DechoiError
from dechoi_ros.synthesis.interaction import Interaction


def fake_interaction(frames: int = 12, seed: int = 0) -> Interaction:
    rng = np.random.default_rng(seed)
    box = trimesh.creation.box((0.4, 0.3, 0.2))
    angles = np.linspace(0, np.pi / 2, frames)
    rot = np.stack([[[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]] for a in angles])
    joints = rng.normal(size=(frames, 24, 3)) * 0.3 + [0, 0, 1]
    return Interaction(
        instruction="Lift the box.", betas=rng.normal(size=16), root_orient=rng.normal(size=(frames, 3)) * 0.1,
        pose_body=rng.normal(size=(frames, 63)) * 0.1, trans=joints[:, 0] + 0.01, joints=joints,
        obj_trans=np.linspace([1, 0, 0.1], [1.5, 0.5, 0.1], frames), obj_rot=rot,
        obj_vertices=box.vertices, obj_faces=box.faces, obj_name="largebox",
        rest_offsets=rng.normal(size=(24, 3)) * 0.1, trans2joint=np.array([0.0, -0.3, 0.0]),
        tg_object_path=np.linspace([1, 0, 0.1], [1.5, 0.5, 0.1], frames), tg_root_path=joints[:, 0],
        metadata={"request": {"seed": 3, "goal": [1.5, 0.5]}, "sampler": "ddim", "wall_s": 1.25},
    )


def test_npz_round_trip_keeps_every_field(tmp_path):
    item = fake_interaction()
    path = item.save(tmp_path / "sub" / "motion.npz")
    back = Interaction.load(path)
    for key in ("betas", "root_orient", "pose_body", "trans", "joints", "obj_trans", "obj_rot", "obj_vertices",
                "obj_faces", "rest_offsets", "trans2joint", "tg_object_path", "tg_root_path"):
        assert np.array_equal(getattr(back, key), getattr(item, key)), key
    assert back.instruction == item.instruction and back.obj_name == "largebox" and back.fps == 30
    assert back.metadata == item.metadata


def test_load_rejects_foreign_files(tmp_path):
    with pytest.raises(DechoiError, match="nothing.npz"):
        Interaction.load(tmp_path / "nothing.npz")
    other = tmp_path / "other.npz"
    np.savez(other, header=np.array('{"format": "something-else"}'))
    with pytest.raises(DechoiError, match="not a dechoi interaction"):
        Interaction.load(other)


def test_shapes_are_checked():
    item = fake_interaction()
    with pytest.raises(DechoiError, match="joints"):
        Interaction(**{**item.__dict__, "joints": item.joints[:, :22]})


def test_object_pose_places_the_mesh_and_centroid():
    item = fake_interaction()
    world = item.object_world_vertices()
    assert world.shape == (12, 8, 3)
    assert np.allclose(world.mean(axis=1), item.object_centroids())
    assert np.allclose(item.object_mesh(5).vertices, world[5])


def test_hand_contact_follows_hand_distance():
    item = fake_interaction()
    surface = item.object_world_vertices()[:, 0]
    item.joints[:, 22] = surface + [0.0, 0.0, 0.01]   # left hand 1 cm from a corner
    item.joints[:, 23] = surface + [0.0, 0.0, 3.0]
    item.joints[6:, 22] += [0.0, 0.0, 1.0]            # released after frame 5
    contact = item.hand_contact()
    assert contact[:6].all() and not contact[6:].any()


@pytest.mark.parametrize("overlap", [0, 3])
def test_concatenate_cross_fades_the_shared_frames(overlap):
    from scipy.spatial.transform import Rotation

    from dechoi_ros.synthesis.chain import concatenate

    a, b = fake_interaction(frames=12, seed=1), fake_interaction(frames=10, seed=2)
    k = overlap + 1
    # b starts at a's frame 12 - k, as a continued request does
    for key in ("joints", "trans", "obj_trans", "root_orient", "pose_body", "obj_rot"):
        getattr(b, key)[0] = getattr(a, key)[12 - k]
    joined = concatenate([a, b], overlap)
    assert joined.num_frames == 12 + 10 - k
    assert np.allclose(joined.joints[: 12 - k + 1], a.joints[: 12 - k + 1])  # up to the shared frame: a
    assert np.allclose(joined.joints[12:], b.joints[k:])                        # after the overlap: b
    assert np.allclose(joined.joints[11], b.joints[k - 1])                      # blend ends on b
    mid = Rotation.from_matrix(joined.obj_rot)
    assert np.all(np.isfinite(mid.as_rotvec())) and np.allclose(np.linalg.det(joined.obj_rot), 1.0)
    assert joined.metadata["overlap"] == overlap and len(joined.metadata["windows"]) == 2


def test_hand_on_the_middle_of_a_face_is_contact():
    """A box has 8 vertices: contact is measured to its surface, not to the nearest corner."""
    item = fake_interaction()
    rot, trans = item.obj_rot, item.obj_trans
    top_centre = np.einsum("tij,j->ti", rot, [0.0, 0.0, 0.1]) + trans  # the 0.4 x 0.3 x 0.2 box's top face
    item.joints[:, 22] = top_centre + [0.0, 0.0, 0.02]
    item.joints[:, 23] = top_centre + [0.0, 0.0, 2.0]
    corners = item.object_world_vertices()
    assert np.linalg.norm(corners - item.joints[:, 22:23], axis=-1).min() > 0.2  # every corner is far
    assert item.hand_contact().all()
    item.joints[:, 22] += [0.0, 0.0, 0.05]  # 7 cm above the face: free
    assert not item.hand_contact().any()
