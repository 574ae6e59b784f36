"""Hostile checkpoints cost a small multiple of their size, not gigabytes, and are refused naming the file.

Each probe is loaded in a fresh process that reports its peak memory growth over the loader's imports (the ceiling:
200 MB). Before the loader bounded its work: a 3.7 KB stride-0 file took 2.3 GB (2^29 floats) or ended in an
internal error (2^35), a forged hidden size took gigabytes while the network was built, a 200k-deep nesting ended in
``RecursionError``, a deflated entry was inflated in full. The hypothesis fuzz mutates shapes, strides and nesting
of a real checkpoint, in-process, under the same ceiling."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from checkpoint_probes import deep_nesting, deflated, peak_rss_mb, stride_zero
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from wildsim.train import policy
from wildsim.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint

TESTS = Path(__file__).parent
CEILING_MB = 200.0


def _probe(path: Path) -> dict:
    env = os.environ | {"PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, str(TESTS / "checkpoint_probes.py"), str(path)], capture_output=True,
                         text=True, env=env, timeout=300, cwd=os.getcwd())
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _forged_hidden(path: Path) -> Path:
    # A real, tiny policy whose section declares 100,000-wide hidden layers, with its digest recomputed: it passes
    # the digest check, and building that network would take 40 GB.
    sec = policy.policy_section("gaussian", policy.mlp(20, 5, (8,)), 20, 1, (8,))
    save_checkpoint({"algo": "ppo", "policy": sec | {"hidden": [100_000, 100_000]}}, path)
    return path


@pytest.mark.parametrize("make, why", [
    (lambda p: stride_zero(p, 29), "not a contiguous block of its storage"),
    (lambda p: stride_zero(p, 35), "not a contiguous block of its storage"),
    (_forged_hidden, "policy weights do not fit"),
    (deep_nesting, "nests deeper than"),
    (deflated, "is compressed"),
])
def test_a_hostile_checkpoint_is_refused_naming_it_within_the_memory_ceiling(tmp_path, make, why):
    path = make(tmp_path / "hostile.pt")
    assert path.stat().st_size < 2_000_000  # small files: what they claim is the attack
    res = _probe(path)
    assert res["error"] is not None and not res["error"].startswith("UNEXPECTED"), res
    assert str(path) in res["error"] and why in res["error"], res
    assert res["growth_mb"] < CEILING_MB, res


def test_the_command_line_refuses_a_hostile_checkpoint_in_one_line_with_exit_2(tmp_path):
    path = stride_zero(tmp_path / "hostile.pt", 35)
    out = subprocess.run([sys.executable, "-m", "wildsim.eval.evaluate", "--policy", str(path), "--episodes", "1",
                          "--out", str(tmp_path / "ev")], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2, out.stderr
    err = out.stderr.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "internal error" not in err[0]


# The fuzz: a real checkpoint's tree, mutated. ---------------------------------------------------------------------

def _base_tree() -> dict:
    torch.manual_seed(0)
    sec = policy.policy_section("gaussian", policy.mlp(20, 5, (8,)), 20, 1, (8,))
    return {"algo": "ppo", "step": 10, "policy": sec}


_mutation = st.one_of(
    # A stride-0 view of one stored float with any shape (the attack: nothing is stored, everything is claimed).
    st.tuples(st.just("expanded"), st.lists(st.integers(0, 2**20), min_size=1, max_size=4)),
    st.tuples(st.just("nest"), st.integers(1, 900), st.sampled_from(["list", "dict", "tuple"])),
    st.tuples(st.just("reshape"), st.lists(st.integers(0, 64), min_size=1, max_size=3)),
)


def _mutate(tree: dict, kind: str, a, b=None) -> dict:
    w = tree["policy"]["state_dict"]
    name = sorted(w)[0]
    if kind == "expanded":
        w[name] = torch.zeros(1).reshape([1] * len(a)).expand(a)
    elif kind == "nest":
        leaf: object = torch.zeros(2)
        for _ in range(a):
            leaf = [leaf] if b == "list" else {"k": leaf} if b == "dict" else (leaf,)
        tree["extra"] = leaf
    else:
        w[name] = torch.zeros(a)  # a shape the network does not have
    return tree


def _small(tree: dict) -> bool:
    w = tree["policy"]["state_dict"]
    return all(t.numel() <= 1 << 16 for t in w.values())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                 HealthCheck.too_slow])
@given(mutation=_mutation, redigest=st.booleans())
def test_fuzz_mutated_checkpoints_load_or_are_refused_within_the_memory_ceiling(tmp_path_factory, mutation,
                                                                                redigest):
    # Written as an attacker writes them: torch.save of the wrapper, with the content's true digest where it can be
    # computed cheaply (so the file passes the digest check, and only the bounds stand in the way) or a wrong one.
    from wildsim.train.checkpoint import FORMAT, _encode, digest

    if mutation[0] == "expanded":
        assume(math.prod(mutation[1]) < 2**62)  # torch itself refuses a view of more elements (int64 overflow)
    path = tmp_path_factory.mktemp("fuzz") / "m.pt"
    tree = _encode(_mutate(_base_tree(), *mutation), "checkpoint")
    sha = digest(tree) if redigest and _small(tree) and mutation[0] != "nest" else "0" * 64
    torch.save({"format": FORMAT, "sha256": sha, "content": tree}, path)
    before = peak_rss_mb()
    try:
        ckpt = load_checkpoint(path)
        policy.check_section(ckpt["policy"], path)
    except CheckpointError as e:
        assert str(path) in str(e)
    assert peak_rss_mb() - before < CEILING_MB
