"""Calibrating a transmitter: the camera mount (``mount``), the odometry (``odometry``), both in
the loop (``transmitter``), and the docking tolerance from a rig sweep (``rig_tolerance``)."""
