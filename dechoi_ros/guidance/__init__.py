"""Inference guidance for the action generator: tight hand contact, grounded feet (DecHOI)."""
from dechoi_ros.guidance.config import DEFAULT_ENABLED, DEFAULT_GUIDANCE, GuidanceConfig
from dechoi_ros.guidance.hook import GuidanceHook, bps_points, make_guidance_hook

__all__ = ["DEFAULT_ENABLED", "DEFAULT_GUIDANCE", "GuidanceConfig", "GuidanceHook", "bps_points", "make_guidance_hook"]
