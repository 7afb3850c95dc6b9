"""The simulated oil-rig deck: rigs, pymunk physics, sensors, operators, demonstrations."""
