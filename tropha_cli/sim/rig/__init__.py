"""The coil rig's simulators: GRBL stage, SLCAN adapter, charger node, coil physics."""
