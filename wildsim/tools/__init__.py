"""What a user runs and looks at: the command-line conventions (``cli``), benchmarks (``bench``, ``soak``),
offscreen rendering and videos (``render``) and MuJoCo's live viewer (``viewer``).
"""
