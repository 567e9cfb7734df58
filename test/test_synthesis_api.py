"""synthesize() and `dechoi demo` end to end on a tiny random pipeline (real loading, sampling, fitting, files)."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from dechoi_ros.errors import DechoiError
from dechoi_ros.synthesis.api import load_pipeline, synthesize
from dechoi_ros.synthesis.interaction import Interaction
from dechoi_ros.synthesis.request import SynthesisRequest
from synthesis_tiny import write_tiny_checkpoints

INSTRUCTION = "Lift the box, move the box, and put down the box."


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    return write_tiny_checkpoints(tmp_path_factory.mktemp("ckpt"))


@pytest.fixture(scope="module")
def pipeline(checkpoints):
    return load_pipeline(checkpoints)


def request(**kw):
    base = dict(instruction=INSTRUCTION, object="largebox", goal=[1.5, 0.5], sampler="ddim", steps=2, seed=0,
                human={"root_position": [0.1, -0.2], "facing_deg": 20.0},
                object_pose={"position": [1.2, 0.1, 0.0], "rotation": [0.0, 0.0, 0.4]})
    base.update(kw)
    return SynthesisRequest(**base)


@pytest.fixture(scope="module")
def result(pipeline):
    return synthesize(request(), pipeline=pipeline)


def test_motion_is_finite_and_a_full_window(result):
    assert isinstance(result, Interaction) and result.num_frames == 120 and result.fps == 30
    for key in ("root_orient", "pose_body", "trans", "joints", "obj_trans", "obj_rot"):
        assert np.isfinite(getattr(result, key)).all(), key
    assert np.allclose(np.linalg.det(result.obj_rot), 1.0, atol=1e-5)


def test_start_state_is_the_requested_one(result):
    req = request()
    # human: pelvis xy where asked, standing on the floor, facing as asked, the requested pose
    assert np.allclose(result.joints[0, 0, :2], [0.1, -0.2], atol=1e-4)
    floor = result.body_vertices([0])[0, :, 2].min()
    assert abs(floor) < 5e-3
    got = Rotation.from_rotvec(result.root_orient[0])
    assert (got.inv() * Rotation.from_rotvec(req.human.root_orientation)).magnitude() < 1e-3
    pose = Rotation.from_rotvec(result.pose_body[0].reshape(21, 3))
    assert (pose.inv() * Rotation.from_rotvec(req.human.body_pose)).magnitude().max() < 1e-3
    # object: mesh as placed by the request
    from dechoi_ros.objects.catalog import make_object

    mesh = make_object("largebox")
    expected = req.object_pose.rotation @ mesh.vertices.mean(axis=0) + req.object_pose.position
    assert np.allclose(result.object_centroids()[0], expected, atol=1e-4)
    assert np.allclose(result.obj_rot[0], req.object_pose.rotation, atol=1e-4)


def test_goal_is_reached_by_the_last_frame(result):
    end = result.object_centroids()[-1]
    assert np.allclose(end[:2], [1.5, 0.5], atol=1e-4)
    assert np.allclose(end, result.metadata["goal_centroid"], atol=1e-4)
    assert np.allclose(result.tg_object_path[-1, :2], [1.5, 0.5], atol=1e-4)


def test_fixed_seed_is_deterministic_and_seeds_differ(pipeline, result):
    again = synthesize(request(), pipeline=pipeline)
    assert np.array_equal(again.joints, result.joints) and np.array_equal(again.obj_trans, result.obj_trans)
    other = synthesize(request(seed=1), pipeline=pipeline)
    assert not np.allclose(other.joints[1:], result.joints[1:])


def test_several_samples_come_as_a_list(pipeline):
    items = synthesize(request(num_samples=2, steps=1), pipeline=pipeline)
    assert isinstance(items, list) and len(items) == 2
    assert not np.allclose(items[0].joints[1:], items[1].joints[1:])
    assert np.allclose(items[0].joints[0], items[1].joints[0], atol=1e-5)


def test_glb_scene_loads_back_with_body_and_object(result, tmp_path):
    path = result.export_glb(tmp_path / "scene.glb", key_frames=3)
    scene = trimesh.load(path)
    assert isinstance(scene, trimesh.Scene)
    names = set(scene.geometry)
    assert {"body_f000", "body_f060", "body_f119", "object_f000", "object_f119"} <= names
    body = scene.geometry["body_f000"]
    assert len(body.faces) == len(result.body_faces()) and len(body.vertices) >= 9930
    obj_world = scene.dump(concatenate=False)
    placed = {g.metadata.get("name"): g for g in obj_world}
    assert np.allclose(placed["object_f119"].vertices.mean(axis=0),
                       result.object_world_vertices([119])[0].mean(axis=0), atol=1e-3)
    assert len(scene.geometry["object_path"].vertices) == 120


def test_missing_checkpoints_is_one_clear_line(tmp_path):
    with pytest.raises(DechoiError, match="no checkpoint shipped") as info:
        load_pipeline(tmp_path)
    assert "\n" not in str(info.value)


def test_a_continued_request_starts_where_the_last_one_ended(pipeline, result):
    from dechoi_ros.synthesis.request import continue_request

    nxt = synthesize(continue_request(result, goal=[2.0, 1.0], instruction="Push the box.", seed=4), pipeline=pipeline)
    assert np.allclose(nxt.joints[0, 0], result.joints[-1, 0], atol=1e-4)
    assert np.allclose(nxt.object_centroids()[0], result.object_centroids()[-1], atol=1e-4)
    assert np.allclose(nxt.object_centroids()[-1, :2], [2.0, 1.0], atol=1e-4)


def test_a_long_sequence_chains_windows_through_sub_goals(pipeline):
    from dechoi_ros.synthesis.chain import synthesize_sequence

    req = request(steps=1)
    # overlap 0: the second window starts at the first one's last frame, which the goal condition pins
    seq = synthesize_sequence(req, goals=[[1.8, 0.4], [2.6, 1.2]], overlap=0, pipeline=pipeline)
    assert seq.num_frames == 120 + 120 - 1
    assert np.allclose(seq.joints[0, 0, :2], [0.1, -0.2], atol=1e-4)
    centroids = seq.object_centroids()
    assert np.allclose(centroids[-1, :2], [2.6, 1.2], atol=1e-4)
    assert np.allclose(centroids[119, :2], [1.8, 0.4], atol=1e-4)  # the first sub-goal at the joint
    assert np.isfinite(seq.pose_body).all()


def test_an_object_mesh_file_works_like_a_catalog_name(pipeline, tmp_path):
    path = tmp_path / "crate.obj"
    trimesh.creation.box((0.5, 0.4, 0.3)).apply_translation([0.0, 0.0, 0.15]).export(path)
    item = synthesize(request(object=str(path), steps=1), pipeline=pipeline)
    assert len(item.obj_vertices) == 8 and item.obj_name == str(path)
    assert np.allclose(item.object_centroids()[0], request().object_pose.rotation @ [0, 0, 0.15] + [1.2, 0.1, 0.0],
                       atol=1e-4)


def test_a_request_without_sampler_uses_the_measured_choice_beside_the_checkpoints(checkpoints, tmp_path):
    import json
    import shutil

    folder = tmp_path / "ckpt"
    shutil.copytree(checkpoints, folder)
    (folder / "sampler.json").write_text(json.dumps({"sampler": "ddim", "steps": 3}))
    pipe = load_pipeline(folder)
    out = synthesize(request(sampler=None, steps=None), pipeline=pipe)
    assert (out.metadata["sampler"], out.metadata["steps"]) == ("ddim", 3)
    named = synthesize(request(sampler="dpm", steps=None), pipeline=pipe)  # another sampler: its own default
    assert named.metadata["sampler"] == "dpm" and named.metadata["steps"] != 3
