"""pi2_sim: simulated tasks (planar via-point arm, pybullet robot dog) and their ROS executor nodes."""
