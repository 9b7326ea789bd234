"""Device drivers opened by URL: the GRBL stage, the charger over CAN, the Create 2 base, the
camera. ``urls`` resolves ``sim://`` to a simulator through one registry."""
