"""The ground floor: what every other floor uses and that imports nothing of wildsim but itself: geometry
(camera frames, view directions), per-env random streams (``rng``), the names of every MJCF element (``names``),
files written whole (``files``), the machine a result ran on (``machine``) and a checkout's train/eval folders
(``checkout``).
"""
