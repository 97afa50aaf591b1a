"""Studies run from the command line (``python -m climb_env``) on top of the environment."""
