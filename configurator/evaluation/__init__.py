"""One candidate's evaluation: derive, check overlaps, IK and torque at every target."""
