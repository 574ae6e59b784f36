"""The world the task runs in: the MuJoCo scene composed from the MJCF assets (``scene``), the ground and its
vegetation (``terrain``) and the resource map with its points of interest (``resources``).
"""
