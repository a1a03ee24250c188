"""State estimation from the robot's sensors (never from the plant's truth)."""
