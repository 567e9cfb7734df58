"""dechoi_ros.text"""
