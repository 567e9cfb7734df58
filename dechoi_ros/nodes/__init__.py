"""dechoi_ros.nodes"""
