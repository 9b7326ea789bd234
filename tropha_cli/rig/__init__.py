"""Rig procedures: profile, sweep planning, results files, tolerance analysis, reports."""
