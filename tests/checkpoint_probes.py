"""Hostile checkpoint files for tests/test_checkpoint_bounds.py, and a runner that loads one in a fresh process and
reports its peak memory (imported as ``checkpoint_probes``: pytest puts ``tests/`` on the path).

    python tests/checkpoint_probes.py FILE    # prints {"error": ..., "growth_mb": ...} as JSON

Each maker writes a small file (kilobytes) that cost gigabytes, or crashed with a RecursionError, before the
loader bounded its work."""

from __future__ import annotations

import json
import resource
import struct
import sys
import zipfile
from pathlib import Path

import torch


def _legit_archive(path: Path, tree) -> None:
    torch.save(tree, path)


def stride_zero(path: Path, log2_elements: int) -> Path:
    """One float stored, a view of it claiming 2^n elements (stride 0): 2^35 floats would be 128 GiB."""
    big = torch.zeros(1).expand(2**log2_elements)
    _legit_archive(path, {"format": 2, "sha256": "0" * 64, "content": {"policy": {"w": big}}})
    return path


def _pickle_with(content_opcodes: bytes) -> bytes:
    """A protocol-2 pickle of ``{"format": 2, "sha256": "0"*64, "content": {"x": <content>}}``, the content given as
    raw opcodes (what an attacker writes by hand)."""
    def text(s: str) -> bytes:
        b = s.encode()
        return b"X" + struct.pack("<I", len(b)) + b

    return (b"\x80\x02}(" + text("format") + b"K\x02" + text("sha256") + text("0" * 64) + text("content")
            + b"}(" + text("x") + content_opcodes + b"uu.")


def replace_pickle(path: Path, pickle_bytes: bytes) -> Path:
    """A torch.save archive (of a small legit tree) with its ``data.pkl`` replaced by ``pickle_bytes``."""
    legit = path.with_suffix(".legit")
    torch.save({"format": 2}, legit)
    with zipfile.ZipFile(legit) as src, zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as dst:
        for info in src.infolist():
            data = pickle_bytes if info.filename.endswith("/data.pkl") else src.read(info)
            dst.writestr(info.filename, data)
    legit.unlink()
    return path


def deep_nesting(path: Path, depth: int = 200_000) -> Path:
    """Lists nested ``depth`` deep: ``EMPTY_LIST`` depth times, then ``APPEND`` depth - 1 times."""
    return replace_pickle(path, _pickle_with(b"]" * depth + b"a" * (depth - 1)))


def deflated(path: Path, megabytes: int = 256) -> Path:
    """A zip whose data entry is deflated from ``megabytes`` of zeros to a few hundred KB (a decompression bomb)."""
    legit = path.with_suffix(".legit")
    torch.save({"format": 2, "sha256": "0" * 64, "content": {"w": torch.zeros(4)}}, legit)
    with zipfile.ZipFile(legit) as src, zipfile.ZipFile(path, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if "/data/" in info.filename:
                dst.writestr(info.filename, b"\0" * (megabytes << 20), zipfile.ZIP_DEFLATED)
            else:
                dst.writestr(info.filename, data)
    legit.unlink()
    return path


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def probe(path: str) -> dict:
    """Load ``path`` with wildsim's loader (and as a policy); the error (or None) and the peak memory growth, MB."""
    from wildsim.config import resolve
    from wildsim.train import policy
    from wildsim.train.checkpoint import CheckpointError, load_checkpoint

    cfg = resolve("paper-single")
    base = _rss_mb()
    error = None
    for load in (load_checkpoint, lambda p: policy.load(p, cfg)):
        try:
            load(path)
        except CheckpointError as e:
            error = str(e)
        except Exception as e:  # noqa: BLE001  (reported: the test fails on anything but a CheckpointError)
            error = f"UNEXPECTED {type(e).__name__}: {e}"
            break
    return {"error": error, "growth_mb": peak_rss_mb() - base}


def peak_rss_mb() -> float:
    """This process's peak resident memory since it began (``VmHWM``, which, unlike ``ru_maxrss``, does not carry
    over the memory of the process that forked it)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


if __name__ == "__main__":
    print(json.dumps(probe(sys.argv[1])))
