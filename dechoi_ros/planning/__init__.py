"""dechoi_ros.planning"""
