"""The docking scene's simulated world: renderer, receiver robots, the transmitter base."""
