"""The simulator as the interfaces learners know: the learners' own contract (``contract``), Gymnasium,
vector and PettingZoo envs (``envs``, registered as Gymnasium ids by ``registration``), rsl-rl (``rsl``) and
dm_env (``dm``).
"""
