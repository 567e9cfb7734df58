"""TG path projection: an object rests until the person can reach it, and never sinks into the floor."""
import torch
from hypothesis import given, settings, strategies as st

from dechoi_ros.errors import DechoiError
from dechoi_ros.guidance import GuidanceConfig
from dechoi_ros.guidance.paths import RestUntilReachedHook
from dechoi_ros.guidance.terms import onset_contact_loss
from dechoi_ros.models.generators import make_generator
from gen_fixtures import TINY_PIPELINE

import pytest

T = 40
START = torch.tensor([[2.0, 0.0, 0.25]])


def _tg():
    tg = make_generator("tg", **TINY_PIPELINE)
    lo, hi = torch.full((216,), -3.0), torch.full((216,), 3.0)
    tg.set_normalization(lo, hi)
    return tg


def _box_points(half=(0.2, 0.2, 0.25), n=400, seed=0):
    g = torch.Generator().manual_seed(seed)
    p = (torch.rand(n, 3, generator=g) * 2 - 1) * torch.tensor(half)
    face = torch.randint(0, 3, (n,), generator=g)
    sign = torch.where(torch.rand(n, generator=g) > 0.5, 1.0, -1.0)
    p[torch.arange(n), face] = sign * torch.tensor(half)[face]
    return p[None]


def _paths(drift=0.1):
    """Root walks from x = 0 to 1.6 (reaches the box near frame 30); the object drifts from frame 1."""
    frames = torch.arange(T, dtype=torch.float32)
    root = torch.stack([frames / (T - 1) * 1.6, torch.zeros(T), torch.full((T,), 0.9)], -1)
    obj = START[0] + torch.stack([drift * frames / (T - 1), torch.zeros(T), -0.04 * torch.ones(T)], -1)
    obj[0] = START[0]
    return torch.cat([obj, root], -1)[None]


def test_object_is_held_until_the_root_is_in_reach():
    hook = RestUntilReachedHook(_tg(), _box_points(), START, reach=0.55)
    paths = _paths()
    out = hook.project(paths)
    gap = (paths[0, :, 3] - (START[0, 0] - 0.2)).abs()  # root to the box's near face, along x
    far = gap >= 0.55
    assert far[:10].all() and not far[-5:].any()
    assert torch.allclose(out[0, far, :2], START[0, :2].expand(int(far.sum()), 2))
    # after the reach frame the object moves again, and the last frame keeps the planned goal
    assert out[0, -1, 0] == pytest.approx(float(paths[0, -1, 0]))
    assert out[0, -1, 0] > out[0, int(far.sum()), 0]
    assert torch.equal(out[..., 3:], paths[..., 3:])  # the root path is not touched


def test_projection_is_continuous_at_the_reach_frame():
    hook = RestUntilReachedHook(_tg(), _box_points(), START, reach=0.55)
    paths = _paths(drift=0.3)
    out = hook.project(paths)
    steps = (out[0, 1:, :2] - out[0, :-1, :2]).norm(dim=-1)
    moving = steps[steps > 0]
    first = int(torch.nonzero(steps > 0)[0])
    drift_there = float((paths[0, first + 1, :2] - START[0, :2]).norm())
    assert drift_there > 0.2                           # the plan had drifted 20+ cm by then...
    assert moving.max() < 0.05                         # ...yet no step jumps: the rest is re-spread
    assert torch.allclose(moving, moving.mean(), atol=1e-4)  # evenly, for a straight drift


@settings(max_examples=20, deadline=None)
@given(st.floats(-0.3, 0.0), st.floats(0.0, 0.5))
def test_object_never_below_its_resting_height(sink, lift):
    hook = RestUntilReachedHook(_tg(), _box_points(), START, reach=0.55)
    paths = _paths()
    paths[0, 1:, 2] = 0.25
    paths[0, 10:25, 2] = 0.25 + sink   # sinks while out of reach (held at its start anyway)
    paths[0, 34:38, 2] = 0.25 + sink   # and after it is reached
    paths[0, 38:, 2] = 0.25 + lift
    out = hook.project(paths)
    assert (out[0, :, 2] >= 0.25 - 1e-6).all()                       # a 0.5 m tall box: centroid >= 0.25
    assert torch.allclose(out[0, 38:, 2], torch.tensor(0.25 + lift))  # a lift is kept


def test_hook_works_in_normalised_units_and_rejects_bad_reach():
    tg = _tg()
    hook = RestUntilReachedHook(tg, _box_points(), START, reach=0.55)
    paths = _paths()
    x0 = tg.normalize(torch.zeros(1, T, 216).index_copy(-1, tg.channel_index, paths)).index_select(-1, tg.channel_index)
    out = hook(x0)
    lo, hi = tg.feat_lo[tg.channel_index], tg.feat_hi[tg.channel_index]
    assert torch.allclose((out + 1) * 0.5 * (hi - lo) + lo, hook.project(paths), atol=1e-5)
    with pytest.raises(DechoiError):
        RestUntilReachedHook(tg, _box_points(), START, reach=0.0)
    assert GuidanceConfig().rest_reach > 0  # on by default (measured, docs/results/guidance.md)


def test_onset_term_pulls_the_nearest_effector_only_when_the_object_starts_moving():
    t = 20
    centroid = torch.zeros(1, t, 3)
    centroid[0, 10:, 0] = torch.arange(t - 10) * 0.02  # at rest until frame 10, then 2 cm a frame
    # effectors: left hand, right hand, left foot, right foot (object frame); the left foot is nearest
    eff = torch.tensor([0.5, 0.0, 0.0, 0.5, 0.3, 0.0, 0.2, 0.0, 0.0, 0.6, 0.0, 0.0]).reshape(1, 1, 4, 3)
    eff = eff.expand(1, t, 4, 3).clone().requires_grad_(True)
    nearest = torch.zeros(1, t, 4, 3)
    onset_contact_loss(eff, nearest, centroid, 0.005, 0.01, reach=0.6, frames=2, hands=2,
                       hand_preference=0.15).backward()
    pulled = eff.grad.norm(dim=-1)[0]  # (T, 4)
    assert (pulled[9:14, 2] > 0).all()        # the left foot around the onset (first moved frame 11)
    assert (pulled[:9] == 0).all() and (pulled[14:] == 0).all()
    assert (pulled[:, [0, 1, 3]] == 0).all()  # nothing else


def test_onset_term_prefers_a_hand_that_is_almost_as_near():
    t = 6
    centroid = torch.zeros(1, t, 3)
    centroid[0, 3:, 0] = 0.05
    eff = torch.tensor([0.25, 0, 0, 0.9, 0, 0, 0.15, 0, 0, 0.9, 0, 0]).reshape(1, 1, 4, 3)
    eff = eff.expand(1, t, 4, 3).clone().requires_grad_(True)
    onset_contact_loss(eff, torch.zeros(1, t, 4, 3), centroid, 0.005, 0.01, reach=0.6, frames=1,
                       hands=2, hand_preference=0.15).backward()
    g = eff.grad.norm(dim=-1)[0]
    assert g[:, 0].sum() > 0 and g[:, 2].sum() == 0  # the hand 10 cm further than the foot wins


def test_an_object_out_of_reach_does_not_float_when_it_ends_where_it_rests():
    hook = RestUntilReachedHook(_tg(), _box_points(), START, reach=0.55)
    paths = _paths(drift=0.0)
    paths[0, 1:, 2] = 0.25
    paths[0, 35:, 0] = torch.linspace(2.0, 3.5, T - 35)  # kicked: slides away from the person...
    paths[0, 35:-1, 2] = 0.30                          # ...5 cm up in the air
    paths[0, 32:35, 2] = 0.30                          # while the foot is on it (in reach), it may rise
    out = hook.project(paths)
    gap = out[0, :, 0] - 0.2 - paths[0, :, 3]          # root to the box's near face
    far = gap >= 0.55
    assert far[-3:].all() and not far[32:35].any()
    assert torch.allclose(out[0, far, 2], torch.tensor(0.25))      # back on the floor once out of reach
    assert torch.allclose(out[0, 32:35, 2], torch.tensor(0.30))    # within reach it is left alone
    lifted = paths.clone()
    lifted[0, -1, 2] = 0.9                                        # put on a shelf: ends higher
    assert torch.allclose(hook.project(lifted)[0, -3:-1, 2], torch.tensor(0.30))


def test_onset_term_ignores_a_carried_object_that_pauses():
    t = 40
    centroid = torch.zeros(1, t, 3)
    centroid[0, 10:20, 0] = torch.arange(10) * 0.02                          # starts moving at frame 11
    centroid[0, 20:23, 0] = centroid[0, 19, 0]                               # a 3-frame pause...
    centroid[0, 23:, 0] = centroid[0, 19, 0] + torch.arange(1, t - 22) * 0.02  # ...and on again at 23
    eff = torch.full((1, t, 4, 3), 0.1)

    def pulled(rest_frames):
        e = eff.clone().requires_grad_(True)
        onset_contact_loss(e, torch.zeros(1, t, 4, 3), centroid, 0.005, 0.01, reach=0.6, frames=1,
                           rest_frames=rest_frames).backward()
        return torch.nonzero(e.grad.norm(dim=-1)[0].sum(-1)).flatten().tolist()

    assert pulled(0) == [10, 11, 12, 22, 23, 24]
    assert pulled(10) == [10, 11, 12]  # only the start after a long rest is an impact
    assert GuidanceConfig().onset_rest_frames == 10


# ---------------------------------------------------------------- following a plan (issue 23)
def _normalize(tg, paths):
    return tg.normalize(torch.zeros(1, paths.shape[1], 216).index_copy(-1, tg.channel_index, paths)) \
        .index_select(-1, tg.channel_index)


def _metric(tg, x):
    lo, hi = tg.feat_lo[tg.channel_index], tg.feat_hi[tg.channel_index]
    return (x + 1) * 0.5 * (hi - lo) + lo


def _lifted_paths(lift_frame=15, t=T):
    """Object on the floor (centroid 0.25 m) until ``lift_frame``, then lifted to 0.9 m and carried along +x
    while cutting a corner in y; the root walks 0.4 m behind it."""
    from dechoi_ros.guidance.paths import LIFT_HEIGHT  # noqa: F401

    frames = torch.arange(t, dtype=torch.float32)
    u = ((frames - lift_frame) / (t - 1 - lift_frame)).clamp(0, 1)
    obj = torch.stack([2.0 + 1.0 * u, 0.3 * torch.sin(torch.pi * u), torch.where(frames >= lift_frame, 0.9, 0.25)], -1)
    root = obj + torch.tensor([-0.4, 0.0, 0.0])
    root[..., 2] = 0.95
    return obj[None], root[None]


def test_track_projection_follows_the_track_after_the_lift_and_moves_the_root_with_it():
    from dechoi_ros.guidance.paths import TRACK_RAMP, track_projection

    obj, root = _lifted_paths()
    frames = torch.arange(T, dtype=torch.float32)
    u = ((frames - 15) / (T - 1 - 15)).clamp(0, 1)
    track = torch.stack([2.0 + u, torch.zeros(T)], -1)[None]  # the plan goes straight: no corner
    new_obj, new_root = track_projection(obj, root, track, torch.tensor([True]), torch.tensor([0.25]))
    # conditions (first and last frame) and heights unchanged; nothing moves before the lift
    torch.testing.assert_close(new_obj[:, [0, -1]], obj[:, [0, -1]])
    torch.testing.assert_close(new_obj[..., 2], obj[..., 2])
    torch.testing.assert_close(new_obj[:, :15], obj[:, :15])
    torch.testing.assert_close(new_root[:, :15], root[:, :15])
    # from lift + ramp on the object is on the track, the root kept its offset to the object
    after = slice(15 + TRACK_RAMP, T - 1)
    torch.testing.assert_close(new_obj[0, after, :2], track[0, after], atol=1e-5, rtol=0)
    torch.testing.assert_close(new_root - new_obj, root - obj, atol=1e-5, rtol=0)
    # a window without a track is left alone
    same_obj, same_root = track_projection(obj, root, track, torch.tensor([False]), torch.tensor([0.25]))
    torch.testing.assert_close(same_obj, obj)
    torch.testing.assert_close(same_root, root)


def test_track_projection_follows_at_once_when_lifted_from_the_start_and_meets_the_conditions():
    from dechoi_ros.guidance.paths import track_projection

    obj, root = _lifted_paths(lift_frame=0)
    track = torch.stack([torch.linspace(2.1, 3.2, T), torch.full((T,), 0.05)], -1)[None]  # misses start and goal
    new_obj, _ = track_projection(obj, root, track, torch.tensor([True]), torch.tensor([0.25]))
    torch.testing.assert_close(new_obj[:, [0, -1]], obj[:, [0, -1]])  # the track is bent onto the conditions
    from dechoi_ros.guidance.paths import TRACK_CATCH_UP

    s = torch.arange(T) / (T - 1)
    c = (1 - torch.arange(T) / min(TRACK_CATCH_UP, T - 1)).clamp(0, 1)
    c = c * c * (3 - 2 * c)
    bent = track[0] + c[:, None] * (obj[0, 0, :2] - track[0, 0]) + s[:, None] * (obj[0, -1, :2] - track[0, -1])
    torch.testing.assert_close(new_obj[0, 1:-1, :2], bent[1:-1], atol=1e-5, rtol=0)


def test_the_rest_hook_and_the_track_only_hook_follow_the_track():
    from dechoi_ros.guidance.paths import FollowTrackHook

    tg = _tg()
    obj, root = _lifted_paths()
    paths = torch.cat([obj, root], -1)
    track = torch.stack([torch.linspace(2.0, 3.0, T), torch.zeros(T)], -1)[None]
    points = _box_points()
    start = obj[:, 0]
    x0 = _normalize(tg, paths)
    for hook in (RestUntilReachedHook(tg, points, start, 0.55, track, torch.tensor([True])),
                 FollowTrackHook(tg, points, start, track)):
        out = _metric(tg, hook(x0.clone()))
        assert (out[0, 30:-1, 1].abs() < 1e-4).all()  # the corner is no longer cut
        torch.testing.assert_close(out[0, :, 3:] - out[0, :, :3], paths[0, :, 3:] - paths[0, :, :3], atol=1e-4,
                                   rtol=0)
    with pytest.raises(DechoiError, match="track"):
        FollowTrackHook(tg, points, start, track[..., :1])


def test_make_hooks_builds_a_track_hook_with_the_guidance_off(monkeypatch):
    from types import SimpleNamespace

    from dechoi_ros.guidance import make_hooks
    from dechoi_ros.guidance.paths import FollowTrackHook

    tg = _tg()
    pipe = SimpleNamespace(tg=tg, ag=tg, denormalize=lambda x: (x + 1.0) * 3.0 - 3.0)
    bps = torch.zeros(1, 1024, 3)
    track = torch.zeros(1, T, 2)
    assert make_hooks(pipe, bps, torch.zeros(1, 216), None) == (None, None)
    tg_hook, ag_hook = make_hooks(pipe, bps, torch.zeros(1, 216), None, track=track)
    assert isinstance(tg_hook, FollowTrackHook) and ag_hook is None
    rest, _ = make_hooks(pipe, bps, torch.zeros(1, 216), GuidanceConfig(), track=track)
    assert isinstance(rest, RestUntilReachedHook) and rest.track is not None


def test_make_hooks_rests_a_tall_object_on_its_real_bottom_not_the_bps_estimate():
    """Issue 23 (Table 2's floor lamps): the BPS points miss a tall object's bottom, so the rest height came out
    up to 47 cm low; the hook built with the real surface points keeps the centroid at the real rest height."""
    from types import SimpleNamespace

    from dechoi_ros.guidance import make_hooks
    from dechoi_ros.guidance.terms import bps_points
    from dechoi_ros.objects.bps import bps_encode

    lamp = _box_points(half=(0.15, 0.15, 0.7), n=2000)  # 1.4 m tall, centred: rests with its centroid at 0.7 m
    bps = torch.as_tensor(bps_encode(lamp[0].numpy()), dtype=torch.float32)[None]
    tg = _tg()
    pipe = SimpleNamespace(tg=tg, ag=tg, denormalize=lambda x: x)
    start = torch.zeros(1, 216)
    start[0, :3] = torch.tensor([2.0, 0.0, 0.7])
    paths = _paths()
    paths[0, :, 2] = 0.7
    paths[0, 1:, 2] = 0.45  # the TG sinks it 25 cm
    real, _ = make_hooks(pipe, bps, start, GuidanceConfig(), object_points=lamp)
    assert torch.equal(real.points, lamp)
    assert (real.project(paths)[0, :, 2] >= 0.7 - 1e-6).all()
    estimate = -float(bps_points(bps)[0, :, 2].min())
    guessed, _ = make_hooks(pipe, bps, start, GuidanceConfig())  # without the points: the BPS estimate
    assert (guessed.project(paths)[0, :, 2] >= min(estimate, 0.7) - 1e-6).all()


def test_the_projection_skips_steps_above_its_timestep_but_still_follows_a_track():
    from dechoi_ros.guidance.paths import FollowTrackHook

    tg = _tg()
    obj, root = _lifted_paths()
    paths = torch.cat([obj, root], -1)
    track = torch.stack([torch.linspace(2.0, 3.0, T), torch.zeros(T)], -1)[None]
    points, start = _box_points(), obj[:, 0]
    x0 = _normalize(tg, paths)
    early, late = torch.tensor([899]), torch.tensor([299])
    plain = RestUntilReachedHook(tg, points, start, 0.55, max_timestep=300)
    assert torch.equal(plain(x0, None, early), x0)                              # an early step: left as it is
    torch.testing.assert_close(plain(x0, None, late), RestUntilReachedHook(tg, points, start, 0.55)(x0))
    tracked = RestUntilReachedHook(tg, points, start, 0.55, track, torch.tensor([True]), max_timestep=300)
    torch.testing.assert_close(tracked(x0, None, early), FollowTrackHook(tg, points, start, track)(x0))
    assert GuidanceConfig().path_max_timestep == 300 and GuidanceConfig().max_timestep == 300
    with pytest.raises(DechoiError, match="path_max_timestep"):
        GuidanceConfig(path_max_timestep=1001)
