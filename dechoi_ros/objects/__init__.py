"""dechoi_ros.objects"""
