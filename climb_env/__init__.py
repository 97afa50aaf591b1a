"""TwoWallClimb: the hexapod braced between two walls, simulated in PyBullet."""
