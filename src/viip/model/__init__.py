"""Robot models for viip: building the MuJoCo scene viip simulates from a URDF or an MJCF."""
