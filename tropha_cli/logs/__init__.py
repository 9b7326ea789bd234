"""MCAP logs (ROS 2 profile, CDR): reading and writing images, camera info, odometry."""
