"""Checkpoints: nothing in a shared run folder runs code, corruption is reported, malformed policies are refused.

Each test here failed on the code before ``train.checkpoint`` (``torch.load(..., weights_only=False)``, no
digest, no checks of the policy section): the payload ran, the corrupt file loaded and evaluated.
"""

from __future__ import annotations

import errno
import zipfile

import numpy as np
import pytest
import torch

from wildsim.config import ConfigError, resolve
from wildsim.eval import evaluate
from wildsim.sim.simulator import ObsLayout
from wildsim.train import policy, sac, toy
from wildsim.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint


class Payload:
    """Unpickling this runs ``exec`` of a line that writes ``marker``: what an attacker puts in a .pt file."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').write('ran')",)


def _section(obs_dim: int, hidden=(8,)) -> dict:
    torch.manual_seed(0)
    return policy.policy_section("gaussian", policy.mlp(obs_dim, 5, hidden), obs_dim, 1, hidden)


def _paper_section() -> dict:
    cfg = resolve("paper-single")
    return _section(ObsLayout(cfg.n_drones, cfg.n_animals).size)


def _toy_sac_run(tmp_path):
    args = sac.Args(total_steps=400, num_envs=4, eval_every=200, save_every=200, eval_episodes=2, learning_starts=100,
                    batch_size=32, hidden=(16,), out=tmp_path / "run", progress=False)
    return sac.train(args, task=toy.ToyReach)


# ----------------------------------------------------------------------------------------------------------------
# Code execution.


def test_a_checkpoint_carrying_a_pickled_payload_is_refused_and_the_payload_never_runs(tmp_path):
    marker = tmp_path / "payload-ran"
    evil = tmp_path / "evil.pt"
    torch.save({"format": 1, "algo": "ppo", "policy": _paper_section() | {"hook": Payload(marker)}}, evil)
    cfg = resolve("paper-single")
    with pytest.raises(CheckpointError, match=r"evil.pt: refused: .*could run code"):
        policy.load(evil, cfg)
    with pytest.raises(SystemExit, match="evil.pt: refused"):
        evaluate.main(["--policy", str(evil), "--episodes", "1", "--out", str(tmp_path / "out")])
    assert not marker.exists()


def test_resume_from_a_run_folder_whose_last_pt_carries_a_payload_is_refused(tmp_path):
    run = _toy_sac_run(tmp_path)
    marker = tmp_path / "payload-ran"
    torch.save({"format": 2, "sha256": "0", "content": {"algo": "sac", "train": Payload(marker)}}, run / "last.pt")
    with pytest.raises(ConfigError, match="last.pt: refused"):
        sac.train(sac.Args(resume=run, progress=False), task=toy.ToyReach)
    assert not marker.exists()


def test_a_checkpoint_of_the_old_format_holding_numpy_objects_is_refused(tmp_path):
    old = tmp_path / "old.pt"
    sec = _paper_section() | {"obs_norm": (np.zeros(3), np.ones(3))}
    torch.save({"format": 1, "policy": sec}, old)
    with pytest.raises(CheckpointError, match="old.pt: refused: .*numpy"):
        load_checkpoint(old)


# ----------------------------------------------------------------------------------------------------------------
# Corruption and failed writes.


def _data_offsets(path) -> list[tuple[int, int]]:
    """(start, length) in the file of each tensor storage record of a torch.save archive."""
    out = []
    with zipfile.ZipFile(path) as z, open(path, "rb") as f:
        for info in z.infolist():
            if "/data/" in info.filename and info.file_size >= 64:
                f.seek(info.header_offset + 26)
                name_len, extra_len = np.frombuffer(f.read(4), dtype="<u2")
                out.append((info.header_offset + 30 + int(name_len) + int(extra_len), info.file_size))
    return out


def test_random_bytes_in_the_weights_are_reported_as_corruption_naming_the_file(tmp_path):
    path = tmp_path / "best.pt"
    save_checkpoint({"policy": _paper_section()}, path)
    start, length = max(_data_offsets(path), key=lambda r: r[1])
    raw = bytearray(path.read_bytes())
    raw[start + length // 2: start + length // 2 + 64] = np.random.default_rng(0).bytes(64)
    path.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="best.pt: corrupt"):
        policy.load(path, resolve("paper-single"))


def test_random_bytes_anywhere_are_reported_or_change_nothing(tmp_path):
    path = tmp_path / "c.pt"
    tree = {"policy": _paper_section(), "note": "x", "arr": np.arange(50.0)}
    save_checkpoint(tree, path)
    good = path.read_bytes()
    rng = np.random.default_rng(1)
    for _ in range(40):
        raw = bytearray(good)
        at = int(rng.integers(0, len(raw) - 64))
        raw[at: at + 64] = rng.bytes(64)
        path.write_bytes(bytes(raw))
        try:
            got = load_checkpoint(path)
        except CheckpointError as e:
            assert "c.pt" in str(e)
            continue
        np.testing.assert_array_equal(got["arr"], tree["arr"])  # the bytes hit padding: the content is intact
        for k, v in tree["policy"]["state_dict"].items():
            assert torch.equal(got["policy"]["state_dict"][k], v)


def test_a_failed_write_keeps_the_previous_checkpoint_and_leaves_no_temporary_file(tmp_path, monkeypatch):
    path = tmp_path / "last.pt"
    save_checkpoint({"step": 1}, path)
    real_save = torch.save

    def disk_full(obj, f, *a, **kw):
        real_save(obj, f, *a, **kw)
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", disk_full)
    with pytest.raises(OSError, match="No space left"):
        save_checkpoint({"step": 2}, path)
    monkeypatch.undo()
    assert load_checkpoint(path) == {"step": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["last.pt"]


# ----------------------------------------------------------------------------------------------------------------
# Round trip and what can be stored.


def test_every_stored_value_comes_back_exactly_with_its_type():
    tree = {"f32": np.linspace(0, 1, 7, dtype=np.float32).reshape(7, 1), "u32": np.arange(624, dtype=np.uint32),
            "b": np.array([True, False]), "empty": np.zeros((0, 3)), "zero_d": np.array(2.5),
            "scalar": np.float64(0.1), "int_scalar": np.int64(-3), "big": 2**127 + 5, "t": torch.arange(4.0),
            "mt": ("MT19937", np.arange(3, dtype=np.uint32), 624, 0, 0.0), "nested": [{"x": None, "y": "s"}],
            "rng": np.random.default_rng(3).bit_generator.state, "torch_rng": torch.get_rng_state()}
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        save_checkpoint(tree, Path(d) / "t.pt")
        got = load_checkpoint(Path(d) / "t.pt")
    for k in ("f32", "u32", "b", "empty", "zero_d"):
        assert got[k].dtype == tree[k].dtype and got[k].shape == tree[k].shape
        np.testing.assert_array_equal(got[k], tree[k])
    assert type(got["scalar"]) is np.float64 and got["scalar"] == 0.1
    assert type(got["int_scalar"]) is np.int64 and got["int_scalar"] == -3
    assert got["big"] == 2**127 + 5 and torch.equal(got["t"], tree["t"])
    assert isinstance(got["mt"], tuple) and got["mt"][0] == "MT19937" and got["mt"][2:] == (624, 0, 0.0)
    assert got["nested"] == tree["nested"] and got["rng"] == tree["rng"]
    assert torch.equal(got["torch_rng"], tree["torch_rng"])


def test_objects_that_cannot_be_stored_safely_are_refused_when_saving(tmp_path):
    with pytest.raises(TypeError, match=r"checkpoint.a\[0\] is a numpy array of Python objects"):
        save_checkpoint({"a": [np.array([object()])]}, tmp_path / "x.pt")
    with pytest.raises(TypeError, match="checkpoint.s is a set"):
        save_checkpoint({"s": {1, 2}}, tmp_path / "x.pt")
    assert not any(tmp_path.iterdir())


# ----------------------------------------------------------------------------------------------------------------
# Right keys, wrong contents.


@pytest.mark.parametrize("change, message", [
    (lambda s: s | {"obs_dim": "26"}, "obs_dim must be a positive integer"),
    (lambda s: {k: v for k, v in s.items() if k != "obs_dim"}, "obs_dim must be a positive integer"),
    (lambda s: s | {"n_drones": 0}, "n_drones must be a positive integer"),
    (lambda s: s | {"hidden": []}, "hidden must be a non-empty list"),
    (lambda s: s | {"hidden": [16]}, "weights do not fit a gaussian network"),
    (lambda s: s | {"state_dict": {k: v[:1] for k, v in s["state_dict"].items()}}, "weights do not fit"),
    (lambda s: s | {"state_dict": [1, 2]}, "state_dict must map parameter names to tensors"),
    (lambda s: s | {"state_dict": {k: v * np.nan for k, v in s["state_dict"].items()}}, "NaN or infinite"),
    (lambda s: s | {"obs_norm": (np.zeros(2), np.ones(2))}, "obs_norm must be"),
    (lambda s: s | {"obs_norm": (np.zeros(s["obs_dim"]), np.zeros(s["obs_dim"]))}, "scale > 0"),
])
def test_a_policy_section_with_the_right_keys_but_wrong_contents_is_refused(tmp_path, change, message):
    path = tmp_path / "bad.pt"
    save_checkpoint({"policy": change(_paper_section())}, path)
    with pytest.raises(CheckpointError, match=f"bad.pt: policy .*{message}"):
        policy.load(path, resolve("paper-single"))


def test_a_list_for_the_policy_section_is_refused(tmp_path):
    path = tmp_path / "list.pt"
    save_checkpoint({"policy": [1, 2, 3]}, path)
    with pytest.raises(CheckpointError, match="list.pt: not a wildsim checkpoint"):
        policy.load(path, resolve("paper-single"))


def test_a_good_section_still_loads_and_acts(tmp_path):
    path = tmp_path / "good.pt"
    save_checkpoint({"policy": _paper_section()}, path)
    cfg = resolve("paper-single")
    act = policy.load(path, cfg)(np.zeros((2, 1, ObsLayout(cfg.n_drones, cfg.n_animals).size)))
    assert act.shape == (2, 1, 5) and np.isfinite(act).all()
