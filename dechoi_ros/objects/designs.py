"""Procedural designs of the 13 FullBodyManipulation objects: a training design and an unseen one each.

Frame: x is width (left-right), y is depth (front is -y, chair backs at +y), z is up,
metres.  Builders return a list of closed parts; :mod:`dechoi_ros.objects.catalog`
fuses them, puts the result on the floor and centres it.  Sizes follow the real
captured objects roughly (a large box about 0.6 m, the floor lamp about 1.7 m).

Every builder takes a :class:`Dims` that returns the nominal value of a dimension,
or a random variation of it when the catalog asks for a training variation.  The
"unseen" designs are a different construction of the same category (a square
pedal bin instead of a round open one, a pedestal instead of a four-leg table...),
the stand-in for the paper's 3D-FUTURE test objects; training never uses them.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import trimesh

from dechoi_ros.objects.primitives import (
    ball, box, difference, disc, frustum, rod, rotation_x, rounded_box, tapered_box, union,
)

Parts = list[trimesh.Trimesh]


class Dims:
    """Nominal dimensions, or a seeded variation of each (``rel`` is the relative spread)."""

    def __init__(self, rng: np.random.Generator | None) -> None:
        self.rng = rng

    def __call__(self, nominal: float, rel: float = 0.12) -> float:
        if self.rng is None:
            return float(nominal)
        return float(nominal * self.rng.uniform(1.0 - rel, 1.0 + rel))

    def choice(self, nominal: int, options: tuple[int, ...]) -> int:
        """A discrete design choice (number of slats, hooks); the nominal one without a seed."""
        if self.rng is None:
            return nominal
        return int(self.rng.choice(options))


# ----------------------------------------------------------------------------- boxes


def largebox_train(p: Dims) -> Parts:
    """A closed cardboard box, about 0.6 x 0.5 x 0.5 m."""
    w, d, h = p(0.60), p(0.50), p(0.50)
    return [box((w, d, h), (0, 0, h / 2))]


def largebox_unseen(p: Dims) -> Parts:
    """A long, low moving box with hand holes cut into both short sides."""
    w, d, h = p(0.72), p(0.42), p(0.40)
    hole_w, hole_h, depth = p(0.13), p(0.045), 0.05
    zc = h - p(0.09)
    body = box((w, d, h), (0, 0, h / 2))
    holes = [box((depth * 2, hole_w, hole_h), (sx * w / 2, 0, zc)) for sx in (-1, 1)]
    return [difference(body, holes)]


def smallbox_train(p: Dims) -> Parts:
    """A small closed box, about 0.36 x 0.28 x 0.26 m."""
    w, d, h = p(0.36), p(0.28), p(0.26)
    return [box((w, d, h), (0, 0, h / 2))]


def smallbox_unseen(p: Dims) -> Parts:
    """A rounded storage box with an overhanging lid."""
    w, d, h = p(0.32), p(0.32), p(0.20)
    lid_h, over = p(0.04), p(0.012)
    body = rounded_box((w, d, h), radius=p(0.035), center=(0, 0, h / 2))
    lid = rounded_box((w + 2 * over, d + 2 * over, lid_h), radius=0.015, center=(0, 0, h + lid_h / 2 - 0.01))
    return [body, lid]


def plasticbox_train(p: Dims) -> Parts:
    """An open plastic crate with thin walls and a rim lip."""
    w, d, h = p(0.56), p(0.40), p(0.30)
    wall, floor = p(0.015, 0.2), p(0.02, 0.2)
    outer = box((w, d, h), (0, 0, h / 2))
    inner = box((w - 2 * wall, d - 2 * wall, h), (0, 0, floor + h / 2))
    lip_h = 0.025
    lip = difference(box((w + 0.02, d + 0.02, lip_h), (0, 0, h - lip_h / 2)),
                     [box((w - 2 * wall, d - 2 * wall, 2 * lip_h), (0, 0, h))])
    return [difference(outer, [inner]), lip]


def plasticbox_unseen(p: Dims) -> Parts:
    """A tapered tote (wider at the top) with handle slots in the short sides."""
    wb, db, wt, dt, h = p(0.44), p(0.30), p(0.54), p(0.38), p(0.32)
    wall = p(0.014, 0.2)
    outer = tapered_box((wb, db), (wt, dt), 0.0, h)
    inner = tapered_box((wb - 2 * wall, db - 2 * wall), (wt - 2 * wall, dt - 2 * wall), wall * 1.5, h + 0.05)
    slots = [box((0.12, p(0.11), 0.035), (sx * wt / 2, 0, h - 0.05)) for sx in (-1, 1)]
    return [difference(outer, [inner, *slots])]


# ----------------------------------------------------------------------------- suitcase, trashcan


def suitcase_train(p: Dims) -> Parts:
    """An upright hard-shell suitcase on four wheels with a carry handle on top."""
    w, d, h = p(0.42), p(0.25), p(0.62)
    wheel_r = p(0.03, 0.2)
    z0 = 2 * wheel_r - 0.01
    body = rounded_box((w, d, h), radius=0.035, center=(0, 0, z0 + h / 2))
    top = z0 + h
    parts = [body]
    for sx in (-1, 1):
        for sy in (-1, 1):
            cx, cy = sx * (w / 2 - 0.05), sy * (d / 2 - 0.05)
            parts.append(rod(wheel_r, (cx - 0.012, cy, wheel_r), (cx + 0.012, cy, wheel_r)))
            parts.append(box((0.03, 0.03, z0 - wheel_r + 0.02), (cx, cy, (wheel_r + z0 + 0.01) / 2)))
    grip = p(0.16, 0.15)
    for sx in (-1, 1):
        parts.append(rod(0.012, (sx * grip / 2, 0, top - 0.01), (sx * grip / 2, 0, top + 0.045)))
    parts.append(rod(0.014, (-grip / 2 - 0.01, 0, top + 0.04), (grip / 2 + 0.01, 0, top + 0.04)))
    return parts


def suitcase_unseen(p: Dims) -> Parts:
    """A boxy trolley case with its telescopic handle pulled out and two wheels at the back."""
    w, d, h = p(0.40), p(0.22), p(0.56)
    wheel_r = 0.04
    z0 = 0.03
    body = box((w, d, h), (0, 0, z0 + h / 2))
    top = z0 + h
    ext = p(0.38, 0.2)
    yb = d / 2 + 0.012
    parts = [body]
    for sx in (-1, 1):
        parts.append(rod(wheel_r, (sx * (w / 2 - 0.02), yb - 0.02, wheel_r),
                         (sx * (w / 2 - 0.06), yb - 0.02, wheel_r)))
        parts.append(rod(0.011, (sx * 0.11, yb, top - 0.25), (sx * 0.11, yb, top + ext)))
        parts.append(box((0.04, 0.03, 0.05), (sx * 0.11, yb - 0.01, top - 0.2)))
        parts.append(box((0.03, 0.03, 0.05), (sx * (w / 2 - 0.03), -d / 2 + 0.03, z0 / 2 + 0.012)))
    parts.append(box((0.26, 0.03, 0.035), (0, yb, top + ext)))
    parts.append(box((0.04, 0.04, 0.1), (w / 2 + 0.01, 0, z0 + h * 0.55)))  # side handle
    return parts


def trashcan_train(p: Dims) -> Parts:
    """A round open bin, slightly wider at the top, with a rolled rim."""
    rb, rt, h = p(0.14), p(0.17), p(0.52)
    wall = p(0.012, 0.2)
    outer = frustum(rb, rt, 0.0, h)
    inner = frustum(rb - wall, rt - wall, 0.02, h + 0.05)
    rim = difference(disc(rt + 0.012, h - 0.03, h), [disc(rt - wall, h - 0.05, h + 0.02)])
    return [difference(outer, [inner]), rim]


def trashcan_unseen(p: Dims) -> Parts:
    """A square pedal bin: closed lid with a ridge, a foot pedal at the front."""
    w, d, h = p(0.30), p(0.30), p(0.52)
    body = rounded_box((w, d, h), radius=0.025, center=(0, 0, h / 2))
    lid = rounded_box((w + 0.012, d + 0.012, 0.05), radius=0.018, center=(0, 0, h + 0.015))
    ridge = box((w * 0.5, 0.03, 0.03), (0, d * 0.25, h + 0.045))
    pedal = box((w * 0.45, 0.09, 0.025), (0, -d / 2 - 0.035, 0.04))
    return [body, lid, ridge, pedal]


# ----------------------------------------------------------------------------- monitor, lamp, stands


def monitor_train(p: Dims) -> Parts:
    """A flat screen on a rectangular foot and a straight neck."""
    sw, sh, st = p(0.56), p(0.34), p(0.035, 0.2)
    z_bottom = p(0.12, 0.2)
    base_w, base_d = p(0.24), p(0.18)
    screen = box((sw, st, sh), (0, 0, z_bottom + sh / 2))
    back = box((sw * 0.5, 0.045, sh * 0.55), (0, st / 2 + 0.015, z_bottom + sh / 2))
    neck_y = st / 2 + 0.045
    neck = box((0.06, 0.025, z_bottom + sh * 0.5), (0, neck_y, (z_bottom + sh * 0.5) / 2 + 0.01))
    base = box((base_w, base_d, 0.015), (0, neck_y - base_d * 0.35, 0.0075))
    return [screen, back, neck, base]


def monitor_unseen(p: Dims) -> Parts:
    """An ultra-wide, thin, tilted screen on a round foot with a slanted arm."""
    sw, sh = p(0.72), p(0.30)
    z_c = p(0.30, 0.15)
    screen = box((sw, 0.02, sh), (0, 0, z_c), rotation=rotation_x(-10))
    base = disc(p(0.12), 0.0, 0.02, (0, 0.10))
    arm = rod(0.022, (0, 0.10, 0.01), (0, 0.03, z_c))
    hub = box((0.12, 0.04, 0.10), (0, 0.02, z_c), rotation=rotation_x(-10))
    return [screen, base, arm, hub]


def floorlamp_train(p: Dims) -> Parts:
    """A standing lamp: weighted round base, thin pole, drum shade at about 1.7 m."""
    top = p(1.70, 0.08)
    shade_h, r_low, r_high = p(0.28), p(0.22), p(0.15)
    base = disc(p(0.15), 0.0, 0.03)
    pole = disc(0.013, 0.02, top - shade_h * 0.4)
    shade = frustum(r_low, r_high, top - shade_h, top)
    return [base, pole, shade]


def floorlamp_unseen(p: Dims) -> Parts:
    """A reading lamp: square base, pole, an arm leaning out and a bell shade facing down."""
    pole_h = p(1.40, 0.08)
    arm_len, lean = p(0.40), np.radians(p(40.0, 0.2))
    side = p(0.26)
    base = box((side, side, 0.04), (0, 0, 0.02))
    pole = disc(0.014, 0.03, pole_h + 0.01)
    tip = np.array([arm_len * np.sin(lean), 0.0, pole_h + arm_len * np.cos(lean)])
    arm = rod(0.011, (0, 0, pole_h), tip)
    joint = ball(0.025, (0, 0, pole_h))
    shade = frustum(p(0.15), 0.05, tip[2] - 0.20, tip[2] + 0.01, (tip[0], 0.0))
    return [base, pole, arm, joint, shade]


def clothesstand_train(p: Dims) -> Parts:
    """A coat rack: cross-shaped feet, a tall pole, hooks angled up at the top and a knob."""
    height, foot = p(1.75, 0.06), p(0.28)
    parts = [box((2 * foot, 0.05, 0.04), (0, 0, 0.02)), box((0.05, 2 * foot, 0.04), (0, 0, 0.02)),
             disc(0.022, 0.02, height - 0.02), ball(0.035, (0, 0, height - 0.03))]
    n_hooks = p.choice(6, (4, 6, 8))
    hook_len = p(0.16)
    for k in range(n_hooks):
        a = 2 * np.pi * k / n_hooks
        z = height - (0.18 if k % 2 == 0 else 0.26)
        start = (0.0, 0.0, z)
        end = (hook_len * 0.75 * np.cos(a), hook_len * 0.75 * np.sin(a), z + hook_len * 0.66)
        parts.append(rod(0.01, start, end, sections=12))
        parts.append(ball(0.016, end))
    return parts


def clothesstand_unseen(p: Dims) -> Parts:
    """A garment rail: two uprights on foot bars, a top rail and a low shelf bar."""
    width, height, foot = p(0.95), p(1.55, 0.08), p(0.46)
    r = 0.016
    parts = []
    for sx in (-1, 1):
        x = sx * width / 2
        parts.append(box((0.04, foot, 0.035), (x, 0, 0.0175)))
        parts.append(rod(r, (x, 0, 0.02), (x, 0, height)))
        parts.append(ball(r * 1.6, (x, 0, height)))
    parts.append(rod(r, (-width / 2, 0, height - 0.01), (width / 2, 0, height - 0.01)))
    parts.append(rod(r * 0.8, (-width / 2, 0, 0.22), (width / 2, 0, 0.22)))
    return parts


def tripod_train(p: Dims) -> Parts:
    """A camera tripod: three splayed legs to a hub, a centre column, a head with a pan handle."""
    hub_z, spread = p(1.05), p(0.45)
    col_top = hub_z + p(0.22)
    parts = [disc(0.045, hub_z - 0.04, hub_z + 0.03), disc(0.017, hub_z - 0.35, col_top)]
    for k in range(3):
        a = np.pi / 2 + 2 * np.pi * k / 3
        foot = (spread * np.cos(a), spread * np.sin(a), 0.012)
        upper = (0.035 * np.cos(a), 0.035 * np.sin(a), hub_z)
        parts.append(rod(0.014, upper, foot, sections=12))
    parts.append(box((0.09, 0.07, 0.06), (0, 0, col_top + 0.025)))
    parts.append(rod(0.009, (0, 0.02, col_top + 0.02), (0, 0.26, col_top - 0.06), sections=12))
    return parts


def tripod_unseen(p: Dims) -> Parts:
    """A low studio stand: short legs braced to the column and a flat square platform."""
    hub_z, spread = p(0.70), p(0.40)
    col_top = hub_z + p(0.25)
    brace_z = hub_z - 0.35
    parts = [disc(0.05, hub_z - 0.05, hub_z + 0.03), disc(0.022, brace_z - 0.03, col_top),
             disc(0.04, brace_z - 0.03, brace_z + 0.03)]
    for k in range(3):
        a = 2 * np.pi * k / 3
        direction = np.array([np.cos(a), np.sin(a), 0.0])
        foot = spread * direction + np.array([0, 0, 0.015])
        upper = 0.04 * direction + np.array([0, 0, hub_z])
        parts.append(rod(0.016, upper, foot, sections=12))
        t = (hub_z - brace_z) / (hub_z - 0.015)
        on_leg = upper + t * (foot - upper)
        parts.append(rod(0.009, (0, 0, brace_z), on_leg, sections=12))
    parts.append(box((0.16, 0.16, 0.02), (0, 0, col_top + 0.01)))
    return parts


# ----------------------------------------------------------------------------- chairs


def woodchair_train(p: Dims) -> Parts:
    """A wooden chair: four square legs, the back legs rising into posts with vertical slats."""
    sw, sd, seat_z = p(0.44), p(0.42), p(0.45, 0.08)
    back_z, leg = p(0.90, 0.08), p(0.035, 0.15)
    seat_t = 0.03
    parts = [box((sw, sd, seat_t), (0, 0, seat_z - seat_t / 2))]
    for sx in (-1, 1):
        x = sx * (sw / 2 - leg / 2)
        parts.append(box((leg, leg, seat_z), (x, -(sd / 2 - leg / 2), seat_z / 2)))
        parts.append(box((leg, leg, back_z), (x, sd / 2 - leg / 2, back_z / 2)))
    y_back = sd / 2 - leg / 2
    parts.append(box((sw - leg, 0.025, 0.07), (0, y_back, back_z - 0.05)))
    n_slats = p.choice(3, (2, 3, 4))
    for k in range(n_slats):
        x = (k - (n_slats - 1) / 2) * (sw - 2 * leg) / (n_slats + 0.5)
        parts.append(box((0.04, 0.015, back_z - seat_z - 0.06), (x, y_back, (back_z + seat_z) / 2 - 0.04)))
    return parts


def woodchair_unseen(p: Dims) -> Parts:
    """A ladder-back chair: round splayed legs, side stretchers, a tall back of horizontal rails."""
    sw, sd, seat_z = p(0.46), p(0.44), p(0.46, 0.08)
    back_z = p(1.02, 0.08)
    seat_t = 0.035
    parts = [rounded_box((sw, sd, seat_t), 0.012, (0, 0, seat_z - seat_t / 2))]
    splay = 0.03
    for sx in (-1, 1):
        x_top = sx * (sw / 2 - 0.03)
        x_foot = x_top + sx * splay
        front_top, front_foot = (x_top, -sd / 2 + 0.03, seat_z), (x_foot, -sd / 2 + 0.03 - splay, 0.015)
        back_foot = (x_foot, sd / 2 - 0.03 + splay, 0.015)
        parts.append(rod(0.018, front_foot, front_top, sections=12))
        parts.append(rod(0.018, back_foot, (x_top, sd / 2 - 0.03, back_z), sections=12))
        z_s = 0.16
        parts.append(rod(0.01, (x_top + sx * splay * 0.6, -sd / 2 + 0.03 - splay * 0.6, z_s),
                         (x_top + sx * splay * 0.6, sd / 2 - 0.03 + splay * 0.6, z_s), sections=10))
    n_rails = p.choice(3, (3, 4))
    for k in range(n_rails):
        z = seat_z + 0.15 + k * (back_z - seat_z - 0.2) / max(n_rails - 1, 1)
        parts.append(box((sw - 0.05, 0.018, 0.06), (0, sd / 2 - 0.03, z)))
    return parts


def whitechair_train(p: Dims) -> Parts:
    """A white plastic (monobloc) armchair: thick round legs, reclined solid back, armrests."""
    sw, sd, seat_z = p(0.48), p(0.44), p(0.43, 0.08)
    back_h, arm_z = p(0.42), p(0.64, 0.06)
    seat_t = 0.04
    parts = [rounded_box((sw, sd, seat_t), 0.015, (0, 0, seat_z - seat_t / 2))]
    back = rounded_box((sw - 0.02, 0.03, back_h), 0.012, (0, 0, 0))
    back.apply_transform(trimesh.transformations.rotation_matrix(np.radians(-12), [1, 0, 0]))
    back.apply_translation((0, sd / 2 - 0.01 + np.sin(np.radians(12)) * back_h / 2, seat_z + back_h / 2 - 0.02))
    parts.append(back)
    for sx in (-1, 1):
        x = sx * (sw / 2 - 0.03)
        parts.append(frustum(0.028, 0.022, 0.0, seat_z - 0.01, (x + sx * 0.02, -sd / 2 + 0.02)))
        parts.append(frustum(0.028, 0.022, 0.0, seat_z - 0.01, (x + sx * 0.02, sd / 2 - 0.01)))
        parts.append(rod(0.02, (x + sx * 0.005, -sd / 2 + 0.04, seat_z - 0.02), (x + sx * 0.005, -sd / 2 + 0.04, arm_z)))
        parts.append(rounded_box((0.05, sd - 0.02, 0.03), 0.01, (x + sx * 0.005, 0.01, arm_z)))
    return parts


def whitechair_unseen(p: Dims) -> Parts:
    """A cantilever chair: a bent tube frame on floor runners, thin seat and back shells, no back legs."""
    sw, sd, seat_z = p(0.46), p(0.46), p(0.45, 0.08)
    back_h = p(0.40)
    r = 0.012
    parts = [rounded_box((sw, sd, 0.025), 0.01, (0, 0, seat_z))]
    back = rounded_box((sw, 0.02, back_h), 0.01, (0, 0, 0))
    back.apply_transform(trimesh.transformations.rotation_matrix(np.radians(-8), [1, 0, 0]))
    back.apply_translation((0, sd / 2 + 0.02, seat_z + back_h / 2 + 0.03))
    parts.append(back)
    for sx in (-1, 1):
        x = sx * (sw / 2 - 0.02)
        runner_back, runner_front = (x, sd / 2 - 0.05, r), (x, -sd / 2, r)
        parts.append(rod(r, runner_back, runner_front, sections=12))
        parts.append(rod(r, runner_front, (x, -sd / 2 + 0.04, seat_z - 0.01), sections=12))
        parts.append(rod(r, (x, -sd / 2 + 0.04, seat_z - 0.01), (x, sd / 2, seat_z - 0.01), sections=12))
        parts.append(rod(r, (x, sd / 2, seat_z - 0.01), (x, sd / 2 + 0.04, seat_z + back_h), sections=12))
    parts.append(rod(r, (-sw / 2 + 0.02, sd / 2 - 0.05, r), (sw / 2 - 0.02, sd / 2 - 0.05, r), sections=12))
    return parts


# ----------------------------------------------------------------------------- tables


def smalltable_train(p: Dims) -> Parts:
    """A side table: rectangular top on four square legs with an apron."""
    w, d, h = p(0.60), p(0.45), p(0.50, 0.1)
    top_t, leg = 0.03, p(0.04, 0.15)
    parts = [box((w, d, top_t), (0, 0, h - top_t / 2))]
    inset = 0.03
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(box((leg, leg, h - 0.01), (sx * (w / 2 - inset - leg / 2), sy * (d / 2 - inset - leg / 2), (h - 0.01) / 2)))
    parts.append(box((w - 2 * inset - 0.01, d - 2 * inset - 0.01, 0.06), (0, 0, h - top_t - 0.025)))
    return parts


def smalltable_unseen(p: Dims) -> Parts:
    """A round pedestal table: disc top, central column, disc foot."""
    r, h = p(0.30), p(0.55, 0.1)
    return [disc(r, h - 0.03, h, sections=64), disc(p(0.035, 0.2), 0.01, h - 0.02),
            disc(p(0.20), 0.0, 0.025, sections=48), disc(0.08, h - 0.06, h - 0.02)]


def largetable_train(p: Dims) -> Parts:
    """A dining table: a 1.2 x 0.7 m top on four legs with an apron."""
    w, d, h = p(1.20), p(0.70), p(0.76, 0.06)
    top_t, leg, inset = 0.035, p(0.05, 0.15), 0.05
    parts = [box((w, d, top_t), (0, 0, h - top_t / 2))]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(box((leg, leg, h - 0.01), (sx * (w / 2 - inset - leg / 2), sy * (d / 2 - inset - leg / 2), (h - 0.01) / 2)))
    apron = difference(box((w - 2 * inset, d - 2 * inset, 0.08), (0, 0, h - top_t - 0.035)),
                       [box((w - 2 * inset - 0.04, d - 2 * inset - 0.04, 0.2), (0, 0, h - top_t - 0.035))])
    parts.append(apron)
    return parts


def largetable_unseen(p: Dims) -> Parts:
    """A trestle table: thick top on two slab legs with feet and a low stretcher beam."""
    w, d, h = p(1.40), p(0.80), p(0.75, 0.06)
    top_t = 0.045
    parts = [box((w, d, top_t), (0, 0, h - top_t / 2))]
    xs = w / 2 - p(0.18)
    for sx in (-1, 1):
        parts.append(box((0.06, d * 0.55, h - top_t - 0.06), (sx * xs, 0, (h - top_t + 0.06) / 2)))
        parts.append(box((0.08, d * 0.85, 0.07), (sx * xs, 0, 0.035)))
        parts.append(box((0.08, d * 0.7, 0.05), (sx * xs, 0, h - top_t - 0.02)))
    parts.append(box((2 * xs, 0.06, 0.08), (0, 0, 0.30)))
    return parts


Builder = Callable[[Dims], Parts]

#: name -> (training design, unseen design)
DESIGNS: dict[str, tuple[Builder, Builder]] = {
    "largebox": (largebox_train, largebox_unseen),
    "smallbox": (smallbox_train, smallbox_unseen),
    "plasticbox": (plasticbox_train, plasticbox_unseen),
    "suitcase": (suitcase_train, suitcase_unseen),
    "trashcan": (trashcan_train, trashcan_unseen),
    "monitor": (monitor_train, monitor_unseen),
    "floorlamp": (floorlamp_train, floorlamp_unseen),
    "clothesstand": (clothesstand_train, clothesstand_unseen),
    "tripod": (tripod_train, tripod_unseen),
    "woodchair": (woodchair_train, woodchair_unseen),
    "whitechair": (whitechair_train, whitechair_unseen),
    "smalltable": (smalltable_train, smalltable_unseen),
    "largetable": (largetable_train, largetable_unseen),
}


def build_parts(name: str, unseen: bool, rng: np.random.Generator | None) -> trimesh.Trimesh:
    """The fused (not yet placed) mesh of one design."""
    builder = DESIGNS[name][1 if unseen else 0]
    return union(builder(Dims(rng)))
