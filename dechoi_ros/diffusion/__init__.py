"""dechoi_ros.diffusion"""
