"""Core: demonstrations, rotations, DMPs, fitting, planning, segmentation (numpy and scipy, no I/O)."""
