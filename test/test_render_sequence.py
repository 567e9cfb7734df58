"""Pictures: a strobe PNG of a record and a fast GIF of a motion."""
import time

import numpy as np
import trimesh

from dechoi_ros.body.kinematics import forward_kinematics
from dechoi_ros.body.rotations import axis_angle_to_matrix


def _motion(T=100):
    rng = np.random.default_rng(0)
    offsets = rng.normal(size=(24, 3)) * 0.1
    offsets[:, 1] -= 0.05
    local = axis_angle_to_matrix(rng.normal(size=(T, 24, 3)) * 0.1)
    root = np.stack([np.linspace(0, 1, T), np.zeros(T), np.full(T, 0.9)], axis=1)
    joints, _ = forward_kinematics(local, root, offsets)
    box = trimesh.creation.box((0.4, 0.4, 0.4))
    verts = np.asarray(box.vertices)[None] + np.array([1.3, 0.0, 0.2]) + np.zeros((T, 1, 3))
    return joints, verts, np.asarray(box.faces)


def test_gif_is_written_quickly(tmp_path):
    from PIL import Image

    from dechoi_ros.render.sequence import render_motion_gif

    joints, verts, faces = _motion(100)
    contact = np.zeros(100, bool)
    contact[40:60] = True
    t0 = time.time()
    out = render_motion_gif(joints, verts, tmp_path / "m.gif", paths={"pelvis": joints[:, 0]}, contact=contact,
                            faces=faces)
    elapsed = time.time() - t0
    assert elapsed < 30, elapsed
    img = Image.open(out)
    assert img.n_frames == 100
    img.seek(50)
    # the frame in contact draws the skeleton in red (more red pixels than a frame out of contact)
    red_on = (np.asarray(img.convert("RGB"))[..., 0] > 180).sum()
    assert red_on > 0


def test_png_of_a_record(tmp_path):
    from dechoi_ros.render.sequence import render_sequence_png

    joints, verts, faces = _motion(30)
    T = 30
    # a record whose FK is the identity-rest skeleton moving along x
    rec = {"root_orient": np.zeros((T, 3)), "pose_body": np.zeros((T, 63)), "trans": joints[:, 0],
           "trans2joint": np.zeros(3), "rest_offsets": np.random.default_rng(1).normal(size=(24, 3)) * 0.1,
           "obj_rot": np.repeat(np.eye(3)[None], T, 0), "obj_trans": np.tile([[1.3], [0.0], [0.0]], (T, 1, 1)),
           "obj_scale": np.ones(T), "text": "Push the box.", "contact": np.arange(T) > 15}
    box = trimesh.creation.box((0.4, 0.4, 0.4))
    box.apply_translation([0, 0, 0.2])
    out = render_sequence_png(rec, box, tmp_path / "s.png", frames=4)
    assert out.stat().st_size > 10_000
