"""dm_control tasks of the Go1: standing, low-level phase tracking, high-level phase modulation."""
