"""Independent truth generator of the blind benchmark (no code shared with correlate.sim)."""
