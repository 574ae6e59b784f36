"""Shared test set-up: one thread per numerical library, and headless rendering (``wildsim/__init__.py`` chooses the
backend, so it is imported before any test imports MuJoCo)."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import wildsim  # noqa: E402, F401  (sets MUJOCO_GL before MuJoCo loads)
