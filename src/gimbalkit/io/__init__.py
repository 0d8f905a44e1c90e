"""Device I/O: sample sources (serial, I2C, logs) and servo sinks. Knows nothing of filters."""
