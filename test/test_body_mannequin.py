"""The shipped mannequin: plain smplx loads it, it looks like a person, poses keep it intact, rebuilds match."""
import numpy as np
import pytest
import smplx
import torch

from dechoi_ros.body.body_model import BodyModel
from dechoi_ros.body.mannequin import MANNEQUIN_PATH, SHAPE_NAMES, build_mannequin
from dechoi_ros.body.mannequin_shape import rest_joints55


@pytest.fixture(scope="module")
def plain() -> smplx.SMPLX:
    """The shipped file through the unmodified smplx package, with its default (PCA hands) options."""
    return smplx.SMPLX(str(MANNEQUIN_PATH), ext="npz", num_betas=16, batch_size=8)


def _edges(faces: np.ndarray) -> np.ndarray:
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def test_plain_smplx_loads_and_runs(plain):
    assert plain.num_betas == 16 and plain.num_expression_coeffs == 10
    with torch.no_grad():
        out = plain(betas=torch.randn(8, 16), body_pose=0.3 * torch.randn(8, 63),
                    left_hand_pose=torch.randn(8, 6), return_verts=True)
    assert out.vertices.shape[1] >= 9930 and torch.isfinite(out.vertices).all()
    assert out.joints.shape[1] == 127  # 55 joints + 21 vertex landmarks + 51 face landmarks


def test_rest_shape_is_human(plain):
    with torch.no_grad():
        out = plain(betas=torch.zeros(8, 16))
    v, J = out.vertices[0].numpy(), out.joints[0].numpy()
    height = np.ptp(v[:, 1])
    assert 1.62 < height < 1.78 and abs(v[:, 1].min()) < 0.01  # ~1.7 m, soles on the floor y = 0
    assert 0.85 < J[0, 1] < 1.0  # pelvis height
    # Head above neck above spine above pelvis; knees between hips and ankles; left joints at +x.
    assert J[15, 1] > J[12, 1] > J[9, 1] > J[6, 1] > J[3, 1] > J[0, 1]
    for hip, knee, ankle in ((1, 4, 7), (2, 5, 8)):
        assert J[hip, 1] > J[knee, 1] > J[ankle, 1] > 0.04
    assert all(J[left, 0] > 0.05 > -0.05 > J[right, 0] for left, right in ((1, 2), (16, 17), (20, 21), (28, 43)))
    # T-pose: the arms are horizontal, the middle-finger bases beyond the wrists (arm span ~ height).
    assert abs(J[20, 1] - J[16, 1]) < 0.03 and J[28, 0] > J[20, 0] + 0.07
    assert 0.9 < np.ptp(v[:, 0]) / height < 1.1
    # smplx's landmark vertices: nose in front of the head, toes in front of heels, fingertips past knuckles.
    nose, lbig, lheel, lmiddle = J[55], J[60], J[62], J[68]
    assert nose[2] > J[15, 2] + 0.08 and 1.5 < nose[1] < 1.7
    assert lbig[2] > lheel[2] + 0.2 and lmiddle[0] > J[28, 0] + 0.06
    # The regressor puts the joints where the rig was designed.
    np.testing.assert_allclose(J[:55], rest_joints55(), atol=2e-3)


def test_mesh_is_one_closed_surface():
    import trimesh

    bm = BodyModel.load()
    mesh = trimesh.Trimesh(bm.rest_vertices(np.zeros(16)), bm.faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0.04
    assert len(mesh.split(only_watertight=False)) == 1


def test_poses_keep_the_mesh_intact():
    """Skinning blends near joints: edges neither tear (stretch) nor collapse to NaN under strong poses."""
    model = smplx.SMPLX(str(MANNEQUIN_PATH), ext="npz", num_betas=16, use_pca=False, flat_hand_mean=True,
                        batch_size=16)
    edges = _edges(model.faces.astype(np.int64))
    rng = np.random.default_rng(0)
    with torch.no_grad():
        rest = model(body_pose=torch.zeros(16, 63)).vertices[0].numpy()
        body = torch.tensor(rng.normal(scale=0.35, size=(16, 63)), dtype=torch.float32)
        hands = torch.tensor(rng.normal(scale=0.4, size=(16, 45)), dtype=torch.float32)
        body[0] = 0.0  # a deep crouch: hips and knees flexed, arms down
        for j, aa in {1: (-1.6, 0, 0.2), 2: (-1.6, 0, -0.2), 4: (2.2, 0, 0), 5: (2.2, 0, 0), 16: (0, 0, -1.3),
                      17: (0, 0, 1.3), 18: (0, -2.0, 0), 19: (0, 2.0, 0)}.items():
            body[0, 3 * (j - 1):3 * j] = torch.tensor(aa)
        posed = model(body_pose=body, left_hand_pose=hands, right_hand_pose=hands).vertices.numpy()
    assert np.isfinite(posed).all()
    rest_len = np.linalg.norm(rest[edges[:, 0]] - rest[edges[:, 1]], axis=1)
    ratio = np.linalg.norm(posed[:, edges[:, 0]] - posed[:, edges[:, 1]], axis=2) / rest_len
    assert ratio.max() < 5.0 and np.quantile(ratio, 0.999) < 2.2
    # Far from the moving joint nothing changes: a rotated elbow leaves the head alone.
    head = BodyModel.load().vertex_sets["body"][rest[:, 1] > 1.6]
    np.testing.assert_allclose(posed[0, head], rest[head], atol=1e-5)


def test_shape_directions_change_height_and_proportions():
    bm = BodyModel.load()
    assert len(SHAPE_NAMES) == 16
    grid = np.concatenate([np.zeros((1, 16)), 2.0 * np.eye(16), -2.0 * np.eye(16)])
    verts = bm.rest_vertices(grid)  # (33, V, 3): rest, +2 on each beta, -2 on each beta
    joints = np.stack([bm.rest_joints(b) for b in grid[[0, 1, 17, 1 + SHAPE_NAMES.index("arm_length"),
                                                         1 + SHAPE_NAMES.index("legs_vs_torso")]]])
    J0, J_up, _, J_arm, J_leg = joints
    height = np.ptp(verts[:, :, 1], axis=1)
    assert height[1] > height[0] + 0.1 and height[17] < height[0] - 0.1  # beta 0: +-2 -> taller / shorter
    assert np.abs(verts[:, :, 1].min(axis=1)).max() < 0.01  # every shape stands on the floor
    assert J_up[15, 1] > J0[15, 1] + 0.1  # the joints follow the shape (J = J_regressor @ v_shaped)
    arm = lambda J: np.linalg.norm(J[20] - J[16])  # noqa: E731
    leg = lambda J: J[1, 1] - J[7, 1]  # noqa: E731
    assert arm(J_arm) > arm(J0) * 1.08 and abs(leg(J_arm) - leg(J0)) < 0.005
    assert leg(J_leg) > leg(J0) * 1.06
    waist = lambda v: np.ptp(v[np.abs(v[:, 1] - 1.06) < 0.02][:, 2])  # noqa: E731
    assert waist(verts[1 + SHAPE_NAMES.index("girth")]) > waist(verts[0]) * 1.1
    delta = np.abs(verts[1:17] - verts[0]).max(axis=(1, 2))
    assert np.all(delta > 0.005) and np.all(delta < 0.3), dict(zip(SHAPE_NAMES, delta.round(3)))  # all act


@pytest.mark.slow
def test_rebuild_gives_the_shipped_arrays():
    built = build_mannequin()
    with np.load(MANNEQUIN_PATH) as shipped:
        assert set(shipped.files) == set(built)
        for key in shipped.files:
            a, b = shipped[key], built[key]
            assert a.shape == b.shape and a.dtype == b.dtype, key
            if np.issubdtype(a.dtype, np.floating):
                np.testing.assert_allclose(a, b, atol=1e-5, err_msg=key)
            else:
                np.testing.assert_array_equal(a, b, err_msg=key)
