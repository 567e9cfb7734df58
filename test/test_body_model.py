"""The body-model adapter: consistency with FK, shapes, vertex sets, caching and bad files."""
import numpy as np
import pytest
import torch

from dechoi_ros.body import skeleton
from dechoi_ros.body.body_model import (
    BodyModel, mannequin_path, rest_offsets_from_joints, trans2joint_from_joints,
)
from dechoi_ros.body.kinematics import forward_kinematics, smplx_params_to_local
from dechoi_ros.errors import BodyModelError
from dechoi_ros.settings import SMPLX_MODEL_ENV


@pytest.fixture(scope="module")
def bm() -> BodyModel:
    return BodyModel.load()


def _random_motion(rng, T, scale=0.5):
    betas = rng.normal(size=16).astype(np.float32)
    root_orient = rng.normal(scale=1.0, size=(T, 3)).astype(np.float32)
    pose_body = rng.normal(scale=scale, size=(T, 63)).astype(np.float32)
    trans = rng.normal(size=(T, 3)).astype(np.float32)
    return betas, root_orient, pose_body, trans


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fk_of_parameters_equals_body_model_joints(bm, seed):
    """The FK used by the models reproduces the body model's own joints (DESIGN's trans2joint relation)."""
    betas, ro, pb, tr = _random_motion(np.random.default_rng(seed), 24)
    out = bm.forward(betas, ro, pb, tr, return_vertices=True)  # the smplx path
    rest = bm.rest_joints(betas)
    fk, _ = forward_kinematics(smplx_params_to_local(ro, pb), tr - trans2joint_from_joints(rest),
                               rest_offsets_from_joints(rest))
    assert out.joints.shape == (24, 24, 3) and out.joints.dtype == np.float32
    assert np.abs(fk - out.joints).max() < 1e-4
    # The pelvis sits at trans - trans2joint; joints-only evaluation gives the same joints.
    np.testing.assert_allclose(out.joints[:, 0], tr - trans2joint_from_joints(rest), atol=1e-5)
    fast = bm.forward(betas, ro, pb, tr, return_vertices=False)
    assert fast.vertices is None and np.abs(fast.joints - out.joints).max() < 1e-4


def test_forward_chunks_agree_with_one_batch(bm):
    betas, ro, pb, tr = _random_motion(np.random.default_rng(3), 10)
    a = bm.forward(betas, ro, pb, tr, chunk=3)
    b = bm.forward(betas, ro, pb, tr, chunk=64)
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-5)
    assert a.vertices.shape == (10, bm.num_vertices, 3)


def test_rest_joints_and_helpers(bm):
    rest = bm.rest_joints(np.zeros((1, 16)))
    assert rest.shape == (24, 3)
    offsets = rest_offsets_from_joints(rest)
    np.testing.assert_allclose(offsets[0], rest[0])
    np.testing.assert_allclose(offsets[22], rest[22] - rest[20], atol=1e-6)
    np.testing.assert_allclose(trans2joint_from_joints(rest), -rest[0])
    # Our 24 joints are the SMPL-X joints at the indices of the skeleton contract.
    with torch.no_grad():
        full = bm.smplx().joints[0].numpy()
    np.testing.assert_allclose(rest, full[list(skeleton.SMPLX_JOINT_INDEX)], atol=1e-6)


def test_forward_torch_is_differentiable(bm):
    betas, ro, pb, tr = _random_motion(np.random.default_rng(4), 3)
    pose = torch.tensor(pb, requires_grad=True)
    betas_t = torch.tensor(betas, requires_grad=True)
    out = bm.forward_torch(betas_t, torch.tensor(ro), pose, torch.tensor(tr), return_vertices=True)
    assert isinstance(out.joints, torch.Tensor) and out.vertices.shape == (3, bm.num_vertices, 3)
    (out.joints[:, skeleton.LEFT_HAND].sum() + out.vertices[:, :10].sum()).backward()
    assert torch.isfinite(pose.grad).all() and pose.grad.abs().sum() > 0
    assert betas_t.grad is not None and betas_t.grad.abs().sum() > 0


def test_model_properties_and_vertex_sets(bm):
    assert bm.num_betas == 16 and bm.is_mannequin
    assert bm.faces.ndim == 2 and bm.faces.shape[1] == 3 and np.issubdtype(bm.faces.dtype, np.integer)
    assert bm.faces.max() < bm.num_vertices
    rest = bm.rest_vertices(np.zeros(16))
    joints = bm.rest_joints(np.zeros(16))
    sets = bm.vertex_sets
    for name in ("left_hand", "right_hand", "hands", "left_foot", "right_foot", "feet", "body"):
        assert len(sets[name]) > 0, name
    assert len(sets["body"]) == bm.num_vertices
    assert not set(sets["left_hand"]) & set(sets["right_hand"])
    assert len(sets["hands"]) == len(sets["left_hand"]) + len(sets["right_hand"])
    # Hands lie around the hand joints, beyond the wrists; feet at the floor around the ankles.
    for name, hand, wrist, sign in (("left_hand", 22, 20, 1), ("right_hand", 23, 21, -1)):
        pts = rest[sets[name]]
        assert np.linalg.norm(pts.mean(0) - joints[hand]) < 0.06
        assert np.all(sign * pts[:, 0] > sign * joints[wrist][0] - 0.06)
    for name, ankle, sign in (("left_foot", 7, 1), ("right_foot", 8, -1)):
        pts = rest[sets[name]]
        assert pts[:, 1].max() < joints[ankle][1] + 0.08 and pts[:, 1].min() < 0.01
        assert np.all(sign * pts[:, 0] > 0)


def test_load_is_cached_and_env_var_is_used(monkeypatch, tmp_path, bm):
    assert BodyModel.load() is bm
    # A file like a real SMPL-X one: no vertex-set keys, so the sets come from the skinning weights.
    copy = tmp_path / "SMPLX_NEUTRAL.npz"
    with np.load(mannequin_path()) as d:
        np.savez_compressed(copy, **{k: d[k] for k in d.files if not k.startswith("vertex_set_")})
    monkeypatch.setenv(SMPLX_MODEL_ENV, str(copy))
    from_env = BodyModel.load()
    assert from_env.path == copy and from_env is not bm and not from_env.is_mannequin
    assert BodyModel.load(tmp_path) is from_env  # a folder: SMPLX_<GENDER>.npz inside
    for name, idx in bm.vertex_sets.items():
        np.testing.assert_array_equal(from_env.vertex_sets[name], idx)
    BodyModel._cache = {k: v for k, v in BodyModel._cache.items() if v is not from_env}  # free its memory


def _one_line(err: BodyModelError, path) -> None:
    msg = str(err)
    assert "\n" not in msg and str(path) in msg


def test_missing_file_raises(tmp_path):
    path = tmp_path / "nope.npz"
    with pytest.raises(BodyModelError) as info:
        BodyModel.load(path)
    _one_line(info.value, path)
    assert "not found" in str(info.value)


def test_garbage_and_incomplete_files_raise(tmp_path):
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"this is not a zip file")
    with pytest.raises(BodyModelError) as info:
        BodyModel.load(garbage)
    _one_line(info.value, garbage)

    incomplete = tmp_path / "incomplete.npz"
    np.savez(incomplete, v_template=np.zeros((10475, 3)), f=np.zeros((10, 3), np.int64))
    with pytest.raises(BodyModelError) as info:
        BodyModel.load(incomplete)
    _one_line(info.value, incomplete)
    assert "missing" in str(info.value) and "J_regressor" in str(info.value)

    small = tmp_path / "small.npz"
    with np.load(mannequin_path()) as d:
        arrays = {k: d[k] for k in d.files}
    arrays["v_template"] = arrays["v_template"][:5000]
    np.savez_compressed(small, **arrays)
    with pytest.raises(BodyModelError, match="9930"):
        BodyModel.load(small)

    wrong = tmp_path / "model.obj"
    wrong.write_text("v 0 0 0\n")
    with pytest.raises(BodyModelError, match="unsupported"):
        BodyModel.load(wrong)


def test_inconsistent_arrays_raise(tmp_path):
    broken = tmp_path / "broken.npz"
    with np.load(mannequin_path()) as d:
        arrays = {k: d[k] for k in d.files}
    arrays["weights"] = arrays["weights"][:, :10]  # 10 joints of skinning for a 55-joint tree
    np.savez_compressed(broken, **arrays)
    with pytest.raises(BodyModelError, match="weights") as info:
        BodyModel.load(broken)
    _one_line(info.value, broken)
    arrays = {k: v for k, v in arrays.items() if k != "weights"}
    arrays["weights"] = np.full((len(arrays["v_template"]), 55), np.nan, np.float32)
    np.savez_compressed(broken, **arrays)
    with pytest.raises(BodyModelError, match="non-finite") as info:
        BodyModel.load(broken)
    _one_line(info.value, broken)


def test_mannequin_is_gender_neutral(bm):
    assert BodyModel.load(gender="female") is bm
    with pytest.raises(BodyModelError, match="gender"):
        BodyModel.load(gender="robot")


def test_cli_body_info_and_bad_model(capsys, tmp_path):
    from dechoi_ros.cli import main

    assert main(["body", "info"]) == 0
    out = capsys.readouterr().out
    assert "mannequin" in out and "left_hand" in out and "height at betas 0: 1.7" in out
    missing = tmp_path / "none.npz"
    assert main(["body", "info", "--model", str(missing)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(missing) in err
