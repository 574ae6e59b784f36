"""Numbers quoted from the paper (Tables 2-5; the pigeons' transfer, Tables 7-8), printed beside ours as
'(paper)' rows and columns."""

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

# Paper Table 3: single-target scaling with D2 drones on one animal (MAPPO): reward, mean distance (m), mean
# angular separation (undefined for one drone).
PAPER_TABLE3 = {
    1: {"total_reward": "0.851 ± 0.012", "distance_m": "96.83 ± 6.727", "angular_separation": "undefined"},
    2: {"total_reward": "0.860 ± 0.003", "distance_m": "136.0 ± 8.928", "angular_separation": "0.844 ± 0.086"},
    3: {"total_reward": "0.700 ± 0.006", "distance_m": "145.5 ± 17.27", "angular_separation": "0.827 ± 0.077"},
}

# Paper Table 4: joint scaling, N D2 drones on N animals: reward, mean distance (m).
PAPER_TABLE4 = {
    1: {"total_reward": "0.851 ± 0.012", "distance_m": "96.83 ± 6.727"},
    2: {"total_reward": "0.760 ± 0.232", "distance_m": "116.1 ± 22.39"},
    3: {"total_reward": "0.439 ± 0.265", "distance_m": "119.4 ± 26.99"},
}

# Paper Table 5: three drones on one animal, team compositions (mixed teams randomly assigned per episode): reward,
# mean angular separation, mean distance (m) per drone type.
PAPER_TABLE5 = {
    "D1,D1,D1": {"total_reward": "0.349 ± 0.090", "angular_separation": "0.701 ± 0.082",
                 "distance_m": {"D1": "113.3 ± 6.997"}},
    "D2,D2,D2": {"total_reward": "0.700 ± 0.006", "angular_separation": "0.827 ± 0.077",
                 "distance_m": {"D2": "145.5 ± 17.27"}},
    "D3,D3,D3": {"total_reward": "0.830 ± 0.113", "angular_separation": "0.818 ± 0.089",
                 "distance_m": {"D3": "185.2 ± 22.00"}},
    "D1,D1,D2": {"total_reward": "0.409 ± 0.009", "angular_separation": "0.824 ± 0.059",
                 "distance_m": {"D1": "114.1 ± 5.696", "D2": "171.2 ± 12.97"}},
    "D1,D1,D3": {"total_reward": "0.489 ± 0.010", "angular_separation": "0.626 ± 0.123",
                 "distance_m": {"D1": "109.6 ± 7.036", "D3": "180.3 ± 16.12"}},
    "D1,D2,D2": {"total_reward": "0.574 ± 0.005", "angular_separation": "0.871 ± 0.059",
                 "distance_m": {"D1": "110.2 ± 7.226", "D2": "145.0 ± 16.27"}},
    "D1,D3,D3": {"total_reward": "0.708 ± 0.007", "angular_separation": "0.773 ± 0.124",
                 "distance_m": {"D1": "110.3 ± 6.232", "D3": "178.5 ± 18.91"}},
    "D2,D2,D3": {"total_reward": "0.778 ± 0.006", "angular_separation": "0.861 ± 0.048",
                 "distance_m": {"D2": "152.0 ± 8.594", "D3": "189.2 ± 12.86"}},
    "D2,D3,D3": {"total_reward": "0.814 ± 0.008", "angular_separation": "0.818 ± 0.088",
                 "distance_m": {"D2": "133.9 ± 13.57", "D3": "171.9 ± 16.36"}},
    "D1,D2,D3": {"total_reward": "0.626 ± 0.009", "angular_separation": "0.734 ± 0.048",
                 "distance_m": {"D1": "100.8 ± 4.596", "D2": "147.9 ± 11.27", "D3": "161.8 ± 9.393"}},
}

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


def paper_best_prior(paper: dict | None, algo: str) -> tuple[str, str] | None:
    """The paper's best unfitted prior of a learner (highest mean total reward in its Table 7) and that total
    reward, from ``paper`` (one dataset's ``PAPER_TRANSFER``), or None where the paper has no such numbers."""
    if paper is None:
        return None
    theirs = {k.split("-", 1)[1]: v for k, v in paper["total_reward"].items() if k.startswith(f"{algo}-")}
    if not theirs:
        return None
    best = max(theirs, key=lambda q: float(theirs[q].split(" ")[0]))
    return best, theirs[best]
