"""Pure physics of the twin (numpy, scipy, numba; never rclpy): parameters, law, models."""
