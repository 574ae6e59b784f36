"""The soak benchmark's verdict (hand-worked) and a short real run of all three soaks."""

from __future__ import annotations

import json

from wildsim.tools import bench, soak


def test_the_verdict_compares_the_end_and_the_peak_with_the_rss_after_warm_up():
    # Ten samples: warm-up is the first fifth, so the reference is the 2nd sample (100 MB).
    flat = soak._verdict([80, 100, 101, 102, 103, 104, 104, 104, 104, 104], 0.05)
    assert flat["rss_after_warmup_mb"] == 100 and flat["growth_after_warmup"] == 0.04 and flat["flat"]
    leaking = soak._verdict([80, 100, 101, 102, 103, 104, 105, 106, 107, 108], 0.05)
    assert leaking["growth_after_warmup"] == 0.08 and not leaking["flat"]
    spike = soak._verdict([80, 100, 100, 120, 100, 100, 100, 100, 100, 100], 0.05)
    assert spike["growth_after_warmup"] == 0.0 and spike["peak_over_warmup"] == 0.2 and not spike["flat"]


def test_a_short_soak_of_every_run_writes_its_json(tmp_path):
    out = tmp_path / "soak.json"
    bench.main(["--soak", "--soak-steps", "20480", "2560", "16", "--out", str(out)])
    result = json.loads(out.read_text())
    assert [r["run"] for r in result["runs"]] == ["kinematic stepping", "dynamic stepping", "video rendering"]
    assert result["runs"][0]["env_steps"] == 20480 and len(result["runs"][0]["rss_mb"]) == 20
    assert result["runs"][2]["frames"] == 16 and result["benchmark"] == "wildsim.tools.bench --soak"
