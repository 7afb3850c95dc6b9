"""Behaviour models per transition and the controllers that drive the robot with them."""
