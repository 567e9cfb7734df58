"""dechoi_ros.synthesis"""
