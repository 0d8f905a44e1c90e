"""The bridge board (``firmware_bridge/``): its wire protocol (COBS framing, CRC-16), the
device clock, the IMU sample source and the two PWM servo outputs as a joint sink."""
