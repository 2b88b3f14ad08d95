"""Core: the placement scene, UR5 kinematics, MuJoCo rollouts, evaluation and cost (no network I/O)."""
