"""Trained policies shipped with the project (installed as the package ``controllers.models``).

Each folder is a run of ``python -m train``: ``model.zip``, its normalisation statistics and a
``metadata.json`` holding the exact command that produced it.
"""
