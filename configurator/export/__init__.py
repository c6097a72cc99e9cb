"""Export of a run's designs as MJCF (MuJoCo's model editor) or URDF: ``configurator export``."""
