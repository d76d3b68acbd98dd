"""Reference motions: the paper's, task-space paths and joint-space ones,
inverse kinematics, and their tabulation at the control ticks."""
