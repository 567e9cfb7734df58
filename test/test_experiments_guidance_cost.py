"""`dechoi bench generators --guidance-cost`: the variants it times, the ratios it reports, the page it writes."""
from __future__ import annotations

import json

import pytest

from dechoi_ros.errors import DechoiError
from dechoi_ros.experiments.guidance_cost import measure, parse_variants, summarize, write_report
from dechoi_ros.experiments.machine import machine_info
from dechoi_ros.synthesis.api import load_pipeline
from synthesis_tiny import write_tiny_checkpoints


def test_variants_are_the_two_baselines_plus_well_formed_extras():
    v = parse_variants(['mt5={"guidance": {"max_timestep": 500}}'])
    assert list(v) == ["unguided", "guided", "mt5"]
    assert v["unguided"] == {"guidance": False, "foot_lock": False} and v["guided"] == {}
    for bad in ("nojson", "x={", 'x=[1]', 'guided={}', '={"a": 1}'):
        with pytest.raises(DechoiError):
            parse_variants([bad])


def test_ratios_are_medians_of_round_means_against_unguided():
    raw = {"variants": {"unguided": {}, "guided": {}}, "rounds": 3,
           "requests": [{"object": "a"}, {"object": "b"}],
           "times": {"unguided|a": {"cpu_s": [1.0, 1.0, 3.0], "wall_s": [1.0, 2.0, 2.0]},
                     "unguided|b": {"cpu_s": [1.0, 1.0, 1.0], "wall_s": [1.0, 2.0, 2.0]},
                     "guided|a": {"cpu_s": [2.0, 3.0, 4.0], "wall_s": [2.0, 2.0, 2.0]},
                     "guided|b": {"cpu_s": [2.0, 3.0, 4.0], "wall_s": [2.0, 2.0, 2.0]}}}
    s = summarize(raw)
    assert s["unguided"]["cpu_s"] == 1.0 and s["unguided"]["cpu_ratio"] == 1.0   # rounds 1, 1, 2 -> median 1
    assert s["guided"]["cpu_s"] == 3.0 and s["guided"]["cpu_ratio"] == 3.0
    assert s["guided"]["cpu_ratio_rounds"] == 2.0                               # 2/1, 3/1, 4/2
    assert s["guided"]["wall_ratio"] == 1.0                                     # 2 / median(1, 2, 2)


def test_a_measured_run_times_every_variant_and_writes_its_page(tmp_path):
    pipe = load_pipeline(write_tiny_checkpoints(tmp_path / "ckpt"))
    variants = parse_variants(['few={"guidance": {"iterations": 1}}'])
    raw = measure(variants, rounds=1, pipeline=pipe, requests=(("largebox", (1.5, 0.5), "Lift the box."),),
                  progress=False)
    assert set(raw["times"]) == {"unguided|largebox", "guided|largebox", "few|largebox"}
    assert all(len(t["cpu_s"]) == 1 and min(t["cpu_s"]) > 0 for t in raw["times"].values())
    raw.update(threads=1, torch="x")
    summary = summarize(raw)
    machine = dict(machine_info(), loadavg_end=(0.0, 0.0, 0.0))
    md, js = write_report(raw, summary, machine, "dechoi bench generators --guidance-cost", tmp_path / "cost.md")
    text = md.read_text()
    g = summary["guided"]
    assert f"| guided | `(shipped defaults)` | {g['cpu_s']:.3f} |" in text
    assert ("met." if g["cpu_ratio"] <= 1.25 else "missed.") in text
    assert json.loads(js.read_text())["summary"]["few"]["cpu_s"] == summary["few"]["cpu_s"]
    with pytest.raises(DechoiError):
        measure(variants, rounds=0, pipeline=pipe)
