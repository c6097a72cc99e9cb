"""Simulation of a run's designs in MuJoCo under their rated torques: ``configurator simulate``."""
