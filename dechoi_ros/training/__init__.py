"""dechoi_ros.training"""
