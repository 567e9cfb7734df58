"""The guidance's faster code paths (issue 21) give what the plain ones gave: FK by the ancestor matmul, Gram-Schmidt
written out, the onset term on its frames only, the hoisted refinement and the vectorised object floor check, each
against a straightforward reference kept here."""
import numpy as np
import pytest
import torch
from scipy.ndimage import maximum_filter1d, uniform_filter1d
from scipy.spatial.transform import Rotation

from dechoi_ros.body.rotations import rot6d_to_matrix
from dechoi_ros.body.skeleton import HAND_JOINTS, NUM_JOINTS, PARENTS
from dechoi_ros.data.features import nearest_rotation
from dechoi_ros.data.layout import JOINT_POS, JOINT_ROT6D, OBJ_POS, OBJ_ROT, ROOT_POS
from dechoi_ros.guidance import GuidanceConfig, closed_form, kernel, make_guidance_hook
from dechoi_ros.guidance.hook import EFFECTOR_FEET
from dechoi_ros.guidance.object_floor import ground_object, heading_rotation
from dechoi_ros.guidance.terms import (consistency_loss, contact_loss, fk_positions, floor_loss, frame_selection,
                                       global_rotations, nearest_points, object_pose, onset_contact_loss,
                                       onset_frames, onset_loss_at, to_object_frame)
from dechoi_ros.models.generators import make_generator
from gen_fixtures import TINY_PIPELINE, metric_windows, normalization, normalize


def _fk_walk(metric, offsets):
    """FK joint by joint (the form the guidance had before issue 21)."""
    rot = rot6d_to_matrix(metric[..., JOINT_ROT6D].reshape(*metric.shape[:-1], 22, 6))
    bones = torch.einsum("ntjac,njc->ntja", rot[:, :, list(PARENTS[1:])], offsets[:, 1:])
    joints = [metric[..., ROOT_POS]]
    for i in range(1, NUM_JOINTS):
        joints.append(joints[PARENTS[i]] + bones[:, :, i - 1])
    return torch.stack(joints, dim=-2)


def test_fk_and_rotations_match_the_joint_by_joint_walk_values_and_gradients():
    feats, offsets = metric_windows(2, frames=12, seed=5)
    feats = feats + 0.05 * torch.randn(feats.shape, generator=torch.Generator().manual_seed(1))  # off the manifold
    rot = rot6d_to_matrix(feats[..., JOINT_ROT6D].reshape(2, 12, 22, 6))
    assert torch.allclose(global_rotations(feats), rot, atol=1e-6)
    weights = torch.randn(2, 12, NUM_JOINTS, 3, generator=torch.Generator().manual_seed(2))
    grads = []
    for fn in (fk_positions, _fk_walk):
        m = feats.clone().requires_grad_(True)
        out = fn(m, offsets)
        (g,) = torch.autograd.grad((out * weights).sum(), m)
        grads.append((out.detach(), g))
    assert torch.allclose(grads[0][0], grads[1][0], atol=1e-5)
    assert torch.allclose(grads[0][1], grads[1][1], atol=1e-4)


def test_the_onset_term_on_its_frames_equals_it_on_all_frames():
    t = 40
    centroid = torch.zeros(2, t, 3)
    centroid[0, 10:, 0] = torch.arange(t - 10) * 0.02                 # window 0: starts moving at 11
    centroid[1, 25:, 1] = torch.arange(t - 25) * 0.03                 # window 1: at 26, later
    g = torch.Generator().manual_seed(0)
    eff = (torch.rand(2, t, 6, 3, generator=g) * 0.5).requires_grad_(True)
    nearest = torch.rand(2, t, 6, 3, generator=g) * 0.1
    kw = dict(target=0.01, reach=0.6, hands=2, hand_preference=0.15)
    full = onset_contact_loss(eff, nearest, centroid, 0.005, frames=3, rest_frames=10, **kw)
    (g_full,) = torch.autograd.grad(full, eff)
    index, valid = frame_selection(onset_frames(centroid, 0.005, frames=3, rest_frames=10))
    assert index.shape == (2, 7) and valid.all()                       # 7 frames each, no padding needed
    pick = lambda x: torch.gather(x, 1, index[..., None, None].expand(-1, -1, 6, 3))  # noqa: E731
    part = onset_loss_at(pick(eff), pick(nearest), valid, **kw)
    (g_part,) = torch.autograd.grad(part, eff)
    assert full > 0 and torch.allclose(part, full, rtol=1e-6)
    assert torch.allclose(g_part, g_full, atol=1e-7)
    centroid[1] = 0.0                                                  # window 1 never moves: padded
    index, valid = frame_selection(onset_frames(centroid, 0.005, frames=3, rest_frames=10))
    assert index.shape == (2, 7) and valid[0].all() and not valid[1].any()
    none = frame_selection(torch.zeros(2, t, dtype=torch.bool))
    assert none[0].shape == (2, 0)


def _reference_refine(hook, x0):
    """The refinement as written before issue 21: every term on every frame, searched every iteration."""
    cfg, ag, points = hook.config, hook.ag, hook.points
    free = (~ag.condition_mask(x0.shape[1])).to(x0.dtype)
    step = torch.full((x0.shape[-1],), cfg.step_size)
    step[JOINT_ROT6D] *= cfg.rotation_step_scale
    step = step * free
    metric = ag.denormalize(x0)
    offsets, pose = hook.rest_offsets, object_pose(metric)
    hands_idx, ends = list(HAND_JOINTS), list(HAND_JOINTS) + list(EFFECTOR_FEET)
    nearest = None
    for _ in range(cfg.iterations):
        metric = metric.detach().requires_grad_(True)
        fk = _fk_walk(metric, offsets)
        joints = metric[..., JOINT_POS].reshape(*metric.shape[:-1], NUM_JOINTS, 3)
        local = to_object_frame(torch.cat([fk[..., hands_idx, :], joints[..., hands_idx, :]], dim=-2), *pose)
        if nearest is None:
            nearest = nearest_points(local, points)
        loss = cfg.contact * contact_loss(local, nearest, cfg.contact_gate, cfg.gate_softness, cfg.contact_target)
        local_ends = to_object_frame(fk[..., ends, :], *pose)
        loss = loss + cfg.onset_contact * onset_contact_loss(
            local_ends, nearest_points(local_ends, points), pose[1], cfg.moving_speed, cfg.contact_target,
            cfg.onset_reach, hands=2, hand_preference=cfg.onset_hand_preference, rest_frames=cfg.onset_rest_frames)
        loss = loss + cfg.consistency * consistency_loss(fk, joints)
        loss = loss + cfg.floor * (floor_loss(fk, cfg.toe_min_height, cfg.ankle_min_height)
                                   + floor_loss(joints, cfg.toe_min_height, cfg.ankle_min_height))
        (grad,) = torch.autograd.grad(loss, metric)
        metric = metric - step * grad
    return torch.where(free.bool(), ag.normalize(metric.detach()), x0)


def _kick_and_lift():
    """``(ag, feats, offsets, points)``: two windows whose object starts moving next to a hand (window 0 at frame 20,
    window 1 at 37, so their onset frames pad differently in the batch)."""
    feats, offsets = metric_windows(2, frames=40, seed=7)
    hands = feats[..., JOINT_POS].reshape(2, 40, 24, 3)
    obj = hands[:, 19:20, HAND_JOINTS[0]] + torch.tensor([0.0, 0.12, 0.0])  # near the left hand at frame 19...
    obj[..., 2] = obj[..., 2].clamp(min=0.1)
    obj = obj.expand(2, 40, 3).clone()                                    # ...at rest until it moves:
    obj[0, 20:] += torch.arange(1, 21)[:, None] * torch.tensor([0.02, 0.0, 0.01])  # window 0 from frame 20 on,
    obj[1, 37:] += torch.arange(1, 4)[:, None] * torch.tensor([0.0, 0.03, 0.0])    # window 1 from 37 on (fewer
    #                                            onset frames before the window's end: padded in the batch)
    feats[..., OBJ_POS] = obj
    feats[..., JOINT_POS] += 0.01 * torch.randn(feats[..., JOINT_POS].shape, generator=torch.Generator().manual_seed(3))
    lo, hi = normalization(feats)
    lo[list(range(12, 84))] -= 1.0
    hi[list(range(12, 84))] += 1.0
    ag = make_generator("ag", **TINY_PIPELINE)
    ag.set_normalization(lo, hi)
    g = torch.Generator().manual_seed(4)
    points = torch.randn(2, 300, 3, generator=g) * torch.tensor([0.1, 0.08, 0.1])
    return ag, feats, offsets, points


def test_the_refinement_equals_the_plain_one_on_a_kick_and_a_lift():
    ag, feats, offsets, points = _kick_and_lift()
    hook = make_guidance_hook(ag, config=GuidanceConfig(), rest_offsets=offsets, object_points_centred=points)
    x0 = normalize(feats, ag.feat_lo, ag.feat_hi)
    index, valid = hook.onset_selection(object_pose(feats))[:2]
    assert valid[0].all() and valid[1].sum() < valid.shape[1] and valid[1].any()  # windows of different onsets
    out, ref = hook.refine(x0), _reference_refine(hook, x0)
    assert set(hook.history[-1]) == {"contact", "onset_contact", "consistency", "floor"}
    assert hook.history[-1]["onset_contact"] > 0 and hook.history[-1]["contact"] > 0
    moved = (ag.denormalize(ref) - feats).abs().max()
    assert moved > 1e-3                                                   # the guidance does something here
    assert (ag.denormalize(out) - ag.denormalize(ref)).abs().max() < 1e-5  # and the same thing both ways


def _ground_object_per_frame(f, pts, slack=0.0, levels=21, ramp=4):
    """The object floor check as written before issue 21 (a candidate search per sinking frame)."""
    f = f.copy()
    t = len(f)
    rot = nearest_rotation(f[:, OBJ_ROT].reshape(t, 3, 3))
    cz = f[:, OBJ_POS][:, 2]
    lowest = cz + np.einsum("tij,nj->tni", rot, pts)[..., 2].min(axis=1)
    sinking = lowest < -slack
    sinking[0] = False
    heading = heading_rotation(rot)
    tilt = Rotation.from_matrix(np.einsum("tji,tjk->tik", heading, rot)).as_rotvec()
    grid = np.linspace(0.0, 1.0, levels)
    need = np.zeros(t)
    for i in np.nonzero(sinking)[0]:
        cands = heading[i] @ Rotation.from_rotvec((1.0 - grid)[:, None] * tilt[i]).as_matrix()
        low = cz[i] + np.einsum("lij,nj->lni", cands, pts)[..., 2].min(axis=1)
        ok = np.nonzero(low >= -slack)[0]
        need[i] = grid[ok[0]] if ok.size else 1.0
    width = 2 * ramp + 1
    s = np.maximum(uniform_filter1d(maximum_filter1d(need, width, mode="nearest"), width, mode="nearest"), need)
    s[0] = 0.0
    idx = np.nonzero(s > 0)[0]
    new_rot = rot.copy()
    untilt = Rotation.from_rotvec((1.0 - s[idx])[:, None] * tilt[idx]).as_matrix()
    new_rot[idx] = np.einsum("tij,tjk->tik", heading[idx], untilt)
    f[idx, OBJ_ROT] = new_rot[idx].reshape(-1, 9)
    low = cz + np.einsum("tij,nj->tni", new_rot, pts)[..., 2].min(axis=1)
    f[:, OBJ_POS.start + 2] += np.where(np.arange(t) > 0, np.maximum(0.0, -slack - low), 0.0)
    return f


def test_the_vectorised_object_floor_check_equals_the_per_frame_search():
    rng = np.random.default_rng(0)
    box = rng.uniform(-1, 1, size=(600, 3))
    box[np.arange(600), rng.integers(0, 3, 600)] = rng.choice([-1.0, 1.0], 600)  # samples on a box's faces
    flat = np.c_[rng.normal(size=(300, 2)) * 0.5, np.zeros(300)]                # no 3D hull: every point is used
    for k in range(8):
        t = 30
        pts = {6: box * np.array([0.3, 0.25, 0.6]), 7: flat}.get(k)
        if pts is None:
            pts = rng.normal(size=(400, 3)) * np.array([0.2, 0.2, rng.uniform(0.3, 0.9)])
        f = np.zeros((t, 216))
        f[:, OBJ_ROT] = Rotation.from_rotvec(rng.normal(size=(t, 3)) * 0.4).as_matrix().reshape(t, 9)
        f[:, OBJ_POS.start + 2] = rng.uniform(0.0 if k == 5 else 0.1, 0.9, size=t)  # the last: some too low
        ref = _ground_object_per_frame(f, pts)
        assert np.abs(ref - f).max() > 0.01                # the check changes these windows
        assert np.allclose(ground_object(f, pts), ref, rtol=0, atol=1e-12)


def _autograd_terms(hook, metric, offsets, pose, nearest, onset):
    m = metric.clone().requires_grad_(True)
    parts, near = hook.terms(m, offsets, pose, nearest, onset)
    (grad,) = torch.autograd.grad(sum(parts.values()), m)
    return grad, {n: float(v.detach()) for n, v in parts.items()}, near


@pytest.mark.parametrize("weights", [
    dict(),                                                              # the shipped terms together
    dict(onset_contact=0.0, consistency=0.0, floor=0.0),                 # each alone
    dict(contact=0.0, consistency=0.0, floor=0.0),
    dict(contact=0.0, onset_contact=0.0, floor=0.0),
    dict(contact=0.0, onset_contact=0.0, consistency=0.0, ankle_min_height=0.3, toe_min_height=0.2),
])
@pytest.mark.parametrize("impl", ["closed_form", "kernel"])
def test_the_closed_form_gradient_equals_autograd_term_by_term(weights, impl):
    ag, feats, offsets, points = _kick_and_lift()
    g = torch.Generator().manual_seed(11)
    feats = feats.clone()
    feats[..., JOINT_ROT6D] += 0.05 * torch.randn(feats[..., JOINT_ROT6D].shape, generator=g)  # off SO(3), and
    feats[..., JOINT_POS] += 0.02 * torch.randn(feats[..., JOINT_POS].shape, generator=g)      # FK != channels
    hook = make_guidance_hook(ag, config=GuidanceConfig(**weights), rest_offsets=offsets, object_points_centred=points)
    pose = object_pose(feats)
    onset = hook.onset_selection(pose)
    ref, ref_parts, ref_near = _autograd_terms(hook, feats, offsets, pose, None, onset)
    fn = closed_form.loss_and_grad if impl == "closed_form" else kernel.loss_and_grad
    grad, parts, near = fn(hook, feats, offsets, pose, None, onset, want_parts=True)
    assert ref.abs().max() > 1e-3                                         # the terms pull on these windows
    assert (near is None and ref_near is None) or torch.equal(near, ref_near)   # the same nearest points
    assert parts.keys() == ref_parts.keys()
    for name, value in ref_parts.items():
        assert parts[name] == pytest.approx(value, rel=1e-5, abs=1e-9), name
    assert torch.allclose(grad, ref, rtol=1e-4, atol=1e-5 * float(ref.abs().max()))


def test_the_kernel_gives_the_closed_forms_gradient_over_several_iterations_and_a_batch():
    ag, feats, offsets, points = _kick_and_lift()
    hook = make_guidance_hook(ag, config=GuidanceConfig(), rest_offsets=offsets, object_points_centred=points)
    pose = object_pose(feats)
    onset = hook.onset_selection(pose)
    a = b = feats
    near_a = near_b = None
    for _ in range(4):                                                    # the hook's loop: nearest points kept
        ga, _, near_a = closed_form.loss_and_grad(hook, a, offsets, pose, near_a, onset)
        gb, _, near_b = kernel.loss_and_grad(hook, b, offsets, pose, near_b, onset)
        assert torch.allclose(ga, gb, rtol=1e-4, atol=1e-5 * float(ga.abs().max()))
        a, b = a - 0.1 * ga, b - 0.1 * gb
    assert kernel.supported(feats) and not kernel.supported(feats.to(torch.float16))


def test_the_hook_takes_autograd_for_terms_the_closed_form_lacks_and_gives_the_same_with_either():
    ag, feats, offsets, points = _kick_and_lift()
    x0 = normalize(feats, ag.feat_lo, ag.feat_hi)
    outs = {}
    for autograd in (False, True):
        hook = make_guidance_hook(ag, config=GuidanceConfig(), rest_offsets=offsets, object_points_centred=points)
        hook.use_autograd = autograd
        outs[autograd] = (hook.refine(x0), hook.history[-1])
    assert (ag.denormalize(outs[False][0]) - ag.denormalize(outs[True][0])).abs().max() < 1e-5
    assert outs[False][1] == pytest.approx(outs[True][1], rel=1e-5)
    assert closed_form.supports(GuidanceConfig())
    assert not closed_form.supports(GuidanceConfig(sliding=1.0))
    assert not closed_form.supports(GuidanceConfig(moving_contact=1.0))


def test_a_hook_reused_on_another_start_frame_or_object_rotation_derives_them_again():
    ag, feats, offsets, points = _kick_and_lift()
    x0 = normalize(feats, ag.feat_lo, ag.feat_hi)
    turned = feats.clone()
    turned[:, 5:, OBJ_ROT] = torch.tensor([0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0])  # the AG's own channels
    moved = turned.clone()
    moved[:, 0, JOINT_POS] += 0.03                                                           # another start frame
    for other in (turned, moved):
        x1 = normalize(other, ag.feat_lo, ag.feat_hi)
        hook = make_guidance_hook(ag, config=GuidanceConfig(), object_points_centred=points)  # offsets from frame 0
        hook.refine(x0)
        reused = hook.refine(x1)
        fresh = make_guidance_hook(ag, config=GuidanceConfig(), object_points_centred=points).refine(x1)
        assert torch.equal(reused, fresh)
