"""dechoi_ros.models"""
