"""Recording and replay of sensor logs (MCAP, CSV, BROAD .mat)."""
