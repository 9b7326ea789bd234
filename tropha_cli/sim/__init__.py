"""Simulators: scene renderer, simulated base, rig simulator, pty and SLCAN adapters."""
