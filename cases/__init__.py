"""Scenes, the runner and the command line (python -m cases)."""
