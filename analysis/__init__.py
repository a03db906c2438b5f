"""Studies over collected data and trained policies: sweeps, statistics and plots."""
