"""dechoi_ros.planning.predictor"""
