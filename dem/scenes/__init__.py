"""Scenes: initial states built from fixed-disk walls and mobile grains."""
