"""The built-in simulator: a tactile sensor and a gripper sharing one simulated world."""
