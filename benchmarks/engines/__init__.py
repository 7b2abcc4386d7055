"""Reference engines: Pinocchio, MuJoCo and PyBullet behind one interface."""
