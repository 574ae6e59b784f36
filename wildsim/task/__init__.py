"""The monitoring task as pure functions over batched arrays: the animals' movement models (``animals``, over
the kernels of ``movement``), disturbance and the animals' response (``disturbance``), the reward and its named
terms (``reward``, ``reward_terms``), episode statistics and ends (``episode``), spawning (``spawn``) and the
fleet's per-drone constants and metrics (``fleet``, ``fleet_metrics``).
"""
