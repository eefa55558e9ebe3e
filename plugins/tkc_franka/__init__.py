"""Franka Panda / FR3 robot through franky-control (imported lazily)."""
