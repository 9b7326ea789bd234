"""Docking logic: the step function shared by live, replay and simulation."""
