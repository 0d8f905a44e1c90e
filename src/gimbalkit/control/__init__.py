"""Pan-tilt control: kinematics, targets, slerp trajectory and the fixed-rate loop."""
