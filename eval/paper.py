"""Numbers quoted from the paper (Table 2; the pigeons' transfer, Tables 7-8), printed beside ours as '(paper)'."""

# Paper Table 2, rule-based rows (mean +- std over 100 episodes).
PAPER_BASELINE = {
    "total_reward": {"crw": "0.772 ± 0.024", "ee": "0.825 ± 0.022", "poi": "0.771 ± 0.022", "lpoi": "0.774 ± 0.018"},
    "distance_reward": {"crw": "0.485 ± 0.006", "ee": "0.497 ± 0.004", "poi": "0.483 ± 0.007",
                        "lpoi": "0.474 ± 0.007"},
    "disturbance_penalty": {"crw": "0.217 ± 0.008", "ee": "0.198 ± 0.008", "poi": "0.215 ± 0.007",
                            "lpoi": "0.207 ± 0.004"},
}

# Paper Table 2, learned rows (mean +- std over 100 episodes).
PAPER_LEARNERS = {
    "dqn": {"total_reward": {"crw": "0.909 ± 0.006", "ee": "0.886 ± 0.009", "poi": "0.916 ± 0.010",
                             "lpoi": "0.855 ± 0.048"},
            "distance_reward": {"crw": "0.585 ± 0.018", "ee": "0.546 ± 0.013", "poi": "0.554 ± 0.010",
                                "lpoi": "0.517 ± 0.009"},
            "disturbance_penalty": {"crw": "0.216 ± 0.016", "ee": "0.193 ± 0.009", "poi": "0.182 ± 0.007",
                                    "lpoi": "0.176 ± 0.009"}},
    "ppo": {"total_reward": {"crw": "0.914 ± 0.013", "ee": "0.911 ± 0.054", "poi": "0.867 ± 0.028",
                             "lpoi": "0.898 ± 0.015"},
            "distance_reward": {"crw": "0.532 ± 0.029", "ee": "0.550 ± 0.020", "poi": "0.467 ± 0.051",
                                "lpoi": "0.522 ± 0.025"},
            "disturbance_penalty": {"crw": "0.170 ± 0.019", "ee": "0.184 ± 0.015", "poi": "0.142 ± 0.037",
                                    "lpoi": "0.169 ± 0.020"}},
    "sac": {"total_reward": {"crw": "0.936 ± 0.004", "ee": "0.919 ± 0.005", "poi": "0.924 ± 0.010",
                             "lpoi": "0.937 ± 0.011"},
            "distance_reward": {"crw": "0.565 ± 0.011", "ee": "0.569 ± 0.010", "poi": "0.527 ± 0.020",
                                "lpoi": "0.573 ± 0.012"},
            "disturbance_penalty": {"crw": "0.184 ± 0.009", "ee": "0.194 ± 0.007", "poi": "0.159 ± 0.012",
                                    "lpoi": "0.189 ± 0.008"}},
}
PAPER_ROWS = {"baseline": PAPER_BASELINE} | PAPER_LEARNERS

# Paper Table 7 (detailed transfer results), pigeons: total reward (mean +- std over 100 GPS replay episodes) of
# each learner trained on each unfitted prior; Table 8: the learners' mean ("learned performance") per prior.
PAPER_TRANSFER = {
    "pigeons": {
        "total_reward": {"baseline": "0.815 ± 0.038",
                         "dqn-crw": "0.883 ± 0.040", "dqn-ee": "0.673 ± 0.321", "dqn-poi": "0.852 ± 0.156",
                         "dqn-lpoi": "0.857 ± 0.026",
                         "ppo-crw": "0.791 ± 0.223", "ppo-ee": "0.822 ± 0.187", "ppo-poi": "0.831 ± 0.163",
                         "ppo-lpoi": "0.773 ± 0.234",
                         "sac-crw": "0.739 ± 0.292", "sac-ee": "0.896 ± 0.108", "sac-poi": "0.894 ± 0.126",
                         "sac-lpoi": "0.925 ± 0.015"},
        "learned_performance": {"crw": 0.804, "ee": 0.797, "poi": 0.859, "lpoi": 0.852},
        "fit_mean": {"crw": 0.245, "ee": 0.265, "poi": 0.169, "lpoi": 0.140},
    },
}
