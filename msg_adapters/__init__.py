"""Pure conversions between ROS 2 messages and numpy arrays (the only library-side code that imports ROS message types)."""
