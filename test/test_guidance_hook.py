"""AG inference guidance: each term moves a constructed x0 the right way, gates, masks, seeds, bad configs."""
import pytest
import torch

from dechoi_ros.body.skeleton import HAND_JOINTS, LEFT_HAND, LEFT_TOE, RIGHT_TOE
from dechoi_ros.data.layout import JOINT_POS, OBJ_POS, ROOT_POS
from dechoi_ros.errors import DechoiError
from dechoi_ros.guidance import GuidanceConfig, make_guidance_hook
from dechoi_ros.guidance.terms import fk_positions
from dechoi_ros.models.generators import make_generator
from gen_fixtures import TINY_PIPELINE, metric_windows, normalization, normalize, tiny_pipeline

TINY = TINY_PIPELINE
CONTACT_ONLY = GuidanceConfig(contact=1.0, consistency=0.0, floor=0.0, sliding=0.0, step_size=0.3, iterations=5)


@pytest.fixture(scope="module")
def windows():
    """Metric windows whose joints are the FK of their rotations, an AG with their normalisation."""
    feats, offsets = metric_windows(2, frames=30, seed=3)
    lo, hi = normalization(feats)
    lo[list(range(12, 84))] -= 1.0  # room for the constructed edits below
    hi[list(range(12, 84))] += 1.0
    ag = make_generator("ag", **TINY)
    ag.set_normalization(lo, hi)
    return feats, offsets, ag


def _sphere(radius=0.03, n=200, seed=0):
    g = torch.Generator().manual_seed(seed)
    d = torch.randn(n, 3, generator=g)
    return radius * d / d.norm(dim=-1, keepdim=True)


def _hand_distance(ag, x, offsets, points):
    """(B, T) distance of the FK left hand and the channel left hand to the nearest object point."""
    m = ag.denormalize(x)
    fk = fk_positions(m, offsets)[..., LEFT_HAND, :]
    ch = m[..., JOINT_POS].reshape(*m.shape[:2], 24, 3)[..., LEFT_HAND, :]
    obj = m[..., None, OBJ_POS] + points[:, None]  # identity object rotation
    return [torch.cdist(h[:, :, None], obj).amin(-1)[..., 0] for h in (fk, ch)]


def _with_object_near_left_hand(feats, offset):
    f = feats.clone()
    f[..., OBJ_POS] = f[..., JOINT_POS].reshape(*f.shape[:2], 24, 3)[..., LEFT_HAND, :] + torch.tensor(offset)
    # keep the right hand far from this small object, so only the left hand is gated in
    return f


def test_contact_term_pulls_a_near_hand_onto_the_object(windows):
    feats, offsets, ag = windows
    f = _with_object_near_left_hand(feats, (0.0, 0.11, 0.0))  # surface 8 cm from the hand
    points = _sphere()[None].expand(len(f), -1, -1)
    x0 = normalize(f, ag.feat_lo, ag.feat_hi)
    hook = make_guidance_hook(ag, config=CONTACT_ONLY, rest_offsets=offsets, object_points_centred=points)
    out = hook(x0, x0, torch.zeros(len(f), dtype=torch.long))
    before, after = _hand_distance(ag, x0, offsets, points), _hand_distance(ag, out, offsets, points)
    for b in before:  # FK hand and channel hand
        assert torch.allclose(b, torch.full_like(b, 0.08), atol=2e-3)
    (fk_b, _), (fk_a, ch_a) = before, after
    # every frame but the conditioned start: the channel hand reaches the surface, the FK hand
    # (moved through the rotations of its short random bones) gets clearly closer
    assert (ch_a[:, 1:] < 0.03).all(), ch_a[:, 1:].max()
    assert (fk_a[:, 1:] < fk_b[:, 1:] - 0.01).all(), (fk_a[:, 1:] - fk_b[:, 1:]).max()
    assert torch.equal(fk_a[:, 0], fk_b[:, 0])
    assert hook.history and hook.history[0]["contact"] > 0


def test_gate_leaves_far_hands_alone(windows):
    feats, offsets, ag = windows
    f = _with_object_near_left_hand(feats, (0.0, 0.6, 0.0))
    # move the right hand away as well: nothing within the 15 cm gate
    points = _sphere()[None].expand(len(f), -1, -1)
    m = ag.denormalize(normalize(f, ag.feat_lo, ag.feat_hi))
    right = m[..., JOINT_POS].reshape(*m.shape[:2], 24, 3)[..., HAND_JOINTS[1], :]
    assert ((right - m[..., OBJ_POS]).norm(dim=-1) > 0.3).all()
    x0 = normalize(f, ag.feat_lo, ag.feat_hi)
    out = make_guidance_hook(ag, config=CONTACT_ONLY, rest_offsets=offsets, object_points_centred=points)(x0)
    assert torch.allclose(out, x0, atol=1e-6)


def test_floor_term_lifts_a_foot_below_the_floor(windows):
    feats, offsets, ag = windows
    f = feats.clone()
    joints = f[..., JOINT_POS].reshape(*f.shape[:2], 24, 3)
    lowest = joints[..., [LEFT_TOE, RIGHT_TOE], 2].amin(-1)  # (B, T)
    f[..., JOINT_POS] = (joints - torch.stack([torch.zeros_like(lowest)] * 2 + [lowest + 0.05], -1)[..., None, :]
                         ).reshape(*f.shape[:2], 72)  # lowest toe 5 cm below the floor in every frame
    f[..., ROOT_POS] = f[..., JOINT_POS][..., :3]
    x0 = normalize(f, ag.feat_lo, ag.feat_hi)
    cfg = GuidanceConfig(contact=0.0, consistency=0.0, floor=1.0, step_size=0.3, iterations=5, ankle_min_height=0.0)
    out = make_guidance_hook(ag, bps=torch.zeros(len(f), 1024, 3), config=cfg)(x0)
    for x in (x0, out):
        m = ag.denormalize(x)
        toes_fk = fk_positions(m, offsets)[:, 1:, [LEFT_TOE, RIGHT_TOE], 2].amin(-1)
        toes_ch = m[:, 1:, JOINT_POS].reshape(len(f), -1, 24, 3)[..., [LEFT_TOE, RIGHT_TOE], 2].amin(-1)
        if x is x0:
            assert torch.allclose(toes_fk, torch.full_like(toes_fk, -0.05), atol=1e-4)
        else:  # the root is conditioned: the FK toes rise only by bending the legs
            assert (toes_ch > -0.01).all(), toes_ch.min()
            assert (toes_fk > -0.045).all(), toes_fk.min()


def test_consistency_term_brings_fk_and_joint_channels_together(windows):
    feats, offsets, ag = windows
    f = feats.clone()
    g = torch.Generator().manual_seed(1)
    f[:, 1:, JOINT_POS] += 0.05 * torch.randn(f[:, 1:, JOINT_POS].shape, generator=g)
    x0 = normalize(f, ag.feat_lo, ag.feat_hi)
    cfg = GuidanceConfig(contact=0.0, consistency=1.0, floor=0.0, step_size=0.3, iterations=3)
    out = make_guidance_hook(ag, bps=torch.zeros(len(f), 1024, 3), config=cfg)(x0)

    def gap(x):
        m = ag.denormalize(x)
        return (fk_positions(m, offsets) - m[..., JOINT_POS].reshape(*m.shape[:2], 24, 3)).norm(dim=-1).mean()

    assert gap(out) < 0.2 * gap(x0)


def test_rest_offsets_come_from_the_start_frame(windows):
    feats, offsets, ag = windows
    f = _with_object_near_left_hand(feats, (0.0, 0.11, 0.0))
    points = _sphere()[None].expand(len(f), -1, -1)
    x0 = normalize(f, ag.feat_lo, ag.feat_hi)
    given = make_guidance_hook(ag, config=CONTACT_ONLY, rest_offsets=offsets, object_points_centred=points)(x0)
    derived = make_guidance_hook(ag, config=CONTACT_ONLY, object_points_centred=points)(x0)
    assert torch.allclose(given, derived, atol=1e-5)


def test_timestep_gate_and_inactive_config(windows):
    feats, offsets, ag = windows
    f = _with_object_near_left_hand(feats, (0.0, 0.11, 0.0))
    points = _sphere()[None].expand(len(f), -1, -1)
    x0 = normalize(f, ag.feat_lo, ag.feat_hi)
    late = GuidanceConfig(**{**CONTACT_ONLY.to_dict(), "max_timestep": 200})
    hook = make_guidance_hook(ag, config=late, object_points_centred=points)
    assert torch.equal(hook(x0, x0, torch.full((2,), 500)), x0)
    assert not torch.equal(hook(x0, x0, torch.full((2,), 100)), x0)
    off = make_guidance_hook(ag, config={"iterations": 0}, object_points_centred=points)
    assert torch.equal(off(x0, x0, torch.zeros(2)), x0)


@pytest.fixture(scope="module")
def tiny_pipe():
    return tiny_pipeline(2)


def _generate(pipe, batch, text, seed, config):
    feats = batch["features"]
    hook = None if config is None else make_guidance_hook(pipe.ag, batch["bps"], config)
    return pipe.generate(feats[:, 0], feats[:, -1, OBJ_POS], batch["bps"], batch["text"], sampler="dpm", steps=4,
                         seed=seed, text_features=text, ag_x0_hook=hook)["features"]


def test_guided_sampling_keeps_conditions_and_is_seeded(tiny_pipe):
    pipe, batch, text = tiny_pipe
    cfg = GuidanceConfig(step_size=0.3, iterations=2)
    a, b = _generate(pipe, batch, text, 5, cfg), _generate(pipe, batch, text, 5, cfg)
    plain = _generate(pipe, batch, text, 5, None)
    assert torch.equal(a, b)
    assert not torch.equal(a, plain)
    feats = batch["features"]
    assert torch.equal(a[:, 0], feats[:, 0])
    assert torch.equal(a[:, -1, OBJ_POS], feats[:, -1, OBJ_POS])
    assert torch.equal(a[..., ROOT_POS], plain[..., ROOT_POS])  # the same TG paths, followed exactly


@pytest.mark.parametrize("settings, word", [
    ({"step_size": -1.0}, "step_size"), ({"iterations": 1.5}, "iterations"), ({"contact_gate": 0.0}, "contact_gate"),
    ({"max_timestep": 2000}, "max_timestep"), ({"weight": 1.0}, "weight"), ({"floor": float("nan")}, "floor"),
    ({"contact_target": 0.2}, "contact_target"), ({"contact": "yes"}, "contact"),
])
def test_bad_config_is_one_line(settings, word):
    with pytest.raises(DechoiError) as err:
        GuidanceConfig.from_dict(settings)
    assert word in str(err.value) and "\n" not in str(err.value)


def test_bad_shapes_are_one_line(windows):
    _, _, ag = windows
    with pytest.raises(DechoiError, match="bps"):
        make_guidance_hook(ag, bps=torch.zeros(2, 10, 3))
    hook = make_guidance_hook(ag, bps=torch.zeros(3, 1024, 3))
    with pytest.raises(DechoiError, match="batch of 2"):
        hook(torch.zeros(2, 30, 216))


def test_moving_contact_pulls_the_closer_hand_only_while_the_object_moves(windows):
    feats, offsets, ag = windows
    f = _with_object_near_left_hand(feats, (0.0, 0.33, 0.0))  # 30 cm: outside the contact gate
    f[:, 15:, OBJ_POS] = f[:, 15:15 + 1, OBJ_POS]  # the object stops half-way
    points = _sphere()[None].expand(len(f), -1, -1)
    x0 = normalize(f, ag.feat_lo, ag.feat_hi)
    cfg = GuidanceConfig(contact=0.0, moving_contact=1.0, consistency=0.0, floor=0.0, step_size=0.3, iterations=5)
    out = make_guidance_hook(ag, config=cfg, rest_offsets=offsets, object_points_centred=points)(x0)
    (_, ch_b), (_, ch_a) = _hand_distance(ag, x0, offsets, points), _hand_distance(ag, out, offsets, points)
    assert (ch_a[:, 1:14] < 0.1).all(), ch_a[:, 1:14].max()       # moving: pulled in from 30 cm
    assert torch.allclose(ch_a[:, 16:], ch_b[:, 16:], atol=1e-6)  # static: left alone


def test_the_schedules_last_step_is_guided_whatever_the_threshold():
    """max_timestep 300 guides dpm-10's last 3 steps; a sampler whose last step is above it (ddim-2: 999, 499) still
    gets that last step guided and its paths projected, so no sampler delivers unguided output."""
    from dechoi_ros.diffusion.schedule import make_sampler
    from dechoi_ros.guidance.config import guided_step

    assert [int(t) for t in make_sampler("dpm", 10).timesteps if guided_step(int(t), 300, 99)] == [299, 199, 99]
    assert [int(t) for t in make_sampler("ddim", 2).timesteps] == [999, 499]
    assert not guided_step(999, 300, 499) and guided_step(499, 300, 499)
    assert not guided_step(499, 300, None)  # a hook never told its schedule keeps the plain threshold
