"""The batched simulator and what steps it: ``simulator.Simulator`` (the step pipeline over the floors below),
its state snapshots (``snapshot``), the one rollout loop (``rollout``) and episode evaluation (``evaluation``).
"""
