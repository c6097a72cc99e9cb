"""CasADi kinematics, static torque and the torque-regularised IK, compiled once per joint count."""
