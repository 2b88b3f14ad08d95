"""Scenes users bring: a scene file and the files it names (bundle.py), resolved to SI units (description.py),
checked (check.py). Pure: MuJoCo builds the model from a description in placectl/sim/scene_build.py."""
