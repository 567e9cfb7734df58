"""dechoi_ros.guidance"""
