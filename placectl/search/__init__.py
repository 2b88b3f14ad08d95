"""Core: policy search over DMP sequences (the thesis's PGPE, PGPE, CMA-ES) and the learning loop."""
