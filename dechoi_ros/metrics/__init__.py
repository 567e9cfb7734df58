"""dechoi_ros.metrics"""
