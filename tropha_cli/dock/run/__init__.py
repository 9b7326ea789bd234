"""Runs of the procedure: one runner over a ``Devices`` interface (``runner``), the simulated
trials, the live transmitter, the replay of a log, the docking log itself, traces and plots."""
