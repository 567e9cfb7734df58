"""dechoi_ros.render"""
