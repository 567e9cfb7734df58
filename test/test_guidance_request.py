"""The guidance switch of synthesis requests and of `dechoi demo` / `dechoi synthesize`."""
from __future__ import annotations

import pytest

from dechoi_ros.cli import build_parser
from dechoi_ros.errors import DechoiError
from dechoi_ros.guidance import DEFAULT_ENABLED, DEFAULT_GUIDANCE, GuidanceConfig
from dechoi_ros.synthesis.request import SynthesisRequest

BASE = dict(instruction="Lift the box.", object="largebox", goal=[1.5, 0.5])


def test_request_guidance_forms():
    assert SynthesisRequest(**BASE, guidance=False).guidance_config() is None
    assert SynthesisRequest(**BASE, guidance=True).guidance_config() == DEFAULT_GUIDANCE
    default = SynthesisRequest(**BASE).guidance_config()
    assert default == (DEFAULT_GUIDANCE if DEFAULT_ENABLED else None)
    custom = SynthesisRequest(**BASE, guidance={"contact": 0.5, "iterations": 2})
    assert custom.guidance_config() == GuidanceConfig(contact=0.5, iterations=2)
    # round trip through the plain dict a request file holds
    again = SynthesisRequest.from_dict(custom.to_dict())
    assert again.guidance_config() == custom.guidance_config()


@pytest.mark.parametrize("value, word", [({"bogus": 1}, "bogus"), ({"step_size": -2}, "step_size"),
                                         ("yes", "guidance")])
def test_bad_request_guidance_is_one_line(value, word):
    with pytest.raises(DechoiError) as err:
        SynthesisRequest(**BASE, guidance=value)
    assert word in str(err.value) and "\n" not in str(err.value)


def test_cli_switches():
    parser = build_parser()
    assert parser.parse_args(["demo", "--no-guidance"]).guidance is False
    assert parser.parse_args(["demo", "--guidance"]).guidance is True
    assert parser.parse_args(["demo"]).guidance is None
    assert parser.parse_args(["synthesize", "--request", "r.yaml", "--no-guidance"]).guidance is False


@pytest.mark.slow
def test_synthesize_records_and_applies_guidance(tmp_path):
    import numpy as np

    from dechoi_ros.synthesis.api import load_pipeline, synthesize
    from synthesis_tiny import write_tiny_checkpoints

    pipe = load_pipeline(write_tiny_checkpoints(tmp_path))
    kw = dict(BASE, sampler="ddim", steps=2, seed=0)
    off = synthesize(SynthesisRequest(**kw, guidance=False), pipeline=pipe)
    on = synthesize(SynthesisRequest(**kw, guidance={"iterations": 2}), pipeline=pipe)
    assert off.metadata["guidance"] is None
    assert on.metadata["guidance"]["iterations"] == 2
    assert np.allclose(on.joints[0], off.joints[0], atol=1e-5)  # the start state is a condition
    assert not np.allclose(on.joints[1:], off.joints[1:])
