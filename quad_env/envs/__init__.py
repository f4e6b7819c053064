"""The Gymnasium API: the env base, its step pipeline, the vector env and the task envs."""
