"""I2C IMU drivers over an injected smbus2 bus, with declarative register maps."""
