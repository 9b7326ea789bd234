"""Pure image computation: features, camera model, calibration, marker detection and pose."""
