"""Transports and device drivers: GRBL stage, charger over CAN, Create 2 base, camera."""
