"""Checkpoint files that run no code when loaded and report corruption, naming the file.

A checkpoint is ``torch.save`` of a plain tree: dicts, lists, tuples, str, int, float, bool, None and torch
tensors. ``save_checkpoint`` stores every numpy array (and numpy scalar) in that tree as a tagged dict of its raw
bytes, dtype and shape, so that ``load_checkpoint`` can use ``torch.load(..., weights_only=True)``: torch's
restricted unpickler, which builds only those types and refuses any other object (a pickled class, a function
call) before it runs.

The file holds ``{"format": FORMAT, "sha256": <digest of the content>, "content": <the tree>}``. The digest is
computed over a canonical encoding of the tree (types, keys, values, every tensor's dtype, shape and bytes), so a
flipped byte anywhere in the data is reported rather than loaded: ``load_checkpoint`` recomputes it and compares.

Writes go to a temporary file in the same folder, flushed to disk, then renamed over the target, so a killed run
never leaves a half-written checkpoint under the real name.

Loading bounds its memory by the file's own size before it allocates anything large (``_check_archive``,
``_check_tree``): the archive's entries must be stored uncompressed and fit in the file; the tree may nest at most
``MAX_DEPTH`` deep and hold at most ``MAX_NODES`` entries; every tensor must be contiguous in its storage (a stride-0
tensor claiming 2^35 elements of a 4-byte storage is refused), and all tensors together may not claim more than
``MAX_TENSOR_RATIO`` times the file's bytes. A hostile file is then refused naming it, at a cost of a small multiple
of its size.

What the digest promises: that the content was not changed since it was written (a flipped byte, a truncation, an
edit that did not recompute it). It is unkeyed: anyone can recompute it, so it says nothing of who wrote the file.
A checkpoint from someone else is safe to load (nothing in it can run, and its size is bounded) but it is their
policy: trust its numbers as much as you trust them.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import struct
import zipfile
from pathlib import Path

import numpy as np
import torch

from wildsim.core import files

FORMAT = 2
_NUMPY_TAG = "__numpy__"
MAX_DEPTH = 64  # nesting of a checkpoint's tree (a training state nests about 8 deep)
MAX_NODES = 1_000_000  # dict entries, list items and leaves of a checkpoint's tree
MAX_TENSOR_RATIO = 4  # all tensors together may claim at most this many times the file's bytes (shared storages)


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable, unsafe, corrupt or does not fit (the message names the file)."""


# Encoding: numpy -> tagged dicts of bytes, everything else as it is. ---------------------------------------------


def _encode(obj, where: str):
    if isinstance(obj, dict):
        return {k: _encode(v, f"{where}.{k}") for k, v in obj.items()}
    if isinstance(obj, list):
        return [_encode(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, tuple):
        return tuple(_encode(v, f"{where}[{i}]") for i, v in enumerate(obj))
    if isinstance(obj, np.ndarray | np.generic):
        arr = np.asarray(obj)
        if arr.dtype.hasobject:
            raise TypeError(f"checkpoint: {where} is a numpy array of Python objects, which cannot be stored safely")
        data = torch.from_numpy(np.ascontiguousarray(arr).reshape(-1).view(np.uint8).copy())  # one copy of the bytes
        return {_NUMPY_TAG: data, "dtype": arr.dtype.str, "shape": list(arr.shape),
                "scalar": isinstance(obj, np.generic)}
    if obj is None or isinstance(obj, bool | int | float | str | torch.Tensor):
        return obj
    raise TypeError(f"checkpoint: {where} is a {type(obj).__name__}; only dicts, lists, tuples, str, numbers, "
                    f"None, tensors and numpy arrays can be stored")


def _decode(obj):
    if isinstance(obj, dict):
        if _NUMPY_TAG in obj:
            arr = obj[_NUMPY_TAG].numpy().view(np.dtype(obj["dtype"])).reshape(obj["shape"]).copy()
            return arr[()] if obj["scalar"] else arr
        return {k: _decode(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v) for v in obj]
    if isinstance(obj, tuple):
        return tuple(_decode(v) for v in obj)
    return obj


# Digest: a canonical byte encoding of the encoded tree. -----------------------------------------------------------


def _feed(h, obj) -> None:
    """Feed ``obj`` into hash ``h``: a type tag, then its content (lengths first, so no two trees collide)."""
    if obj is None:
        h.update(b"N")
    elif isinstance(obj, bool):
        h.update(b"T" if obj else b"F")
    elif isinstance(obj, int):
        s = str(obj).encode()
        h.update(b"i" + struct.pack("<q", len(s)) + s)
    elif isinstance(obj, float):
        h.update(b"f" + struct.pack("<d", obj))
    elif isinstance(obj, str):
        s = obj.encode("utf-8", "surrogatepass")
        h.update(b"s" + struct.pack("<q", len(s)) + s)
    elif isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous()
        head = f"{t.dtype}|{tuple(t.shape)}".encode()
        # hashed in place, not copied (an empty tensor has no bytes, whatever its strides)
        raw = t.reshape(-1).view(torch.uint8).numpy() if t.numel() else np.empty(0, np.uint8)
        h.update(b"t" + struct.pack("<q", len(head)) + head + struct.pack("<q", raw.nbytes))
        h.update(raw)
    elif isinstance(obj, dict):
        h.update(b"d" + struct.pack("<q", len(obj)))
        for k, v in obj.items():
            _feed(h, k)
            _feed(h, v)
    elif isinstance(obj, list | tuple):
        h.update((b"l" if isinstance(obj, list) else b"u") + struct.pack("<q", len(obj)))
        for v in obj:
            _feed(h, v)
    else:  # the restricted unpickler builds nothing else; a stored tree is checked the same way
        raise CheckpointError(f"unexpected {type(obj).__name__} in a checkpoint")


def digest(tree) -> str:
    """SHA-256 of the canonical encoding of an encoded checkpoint tree."""
    h = hashlib.sha256()
    _feed(h, tree)
    return h.hexdigest()


# Files. -----------------------------------------------------------------------------------------------------------


def save_checkpoint(tree: dict, path: str | Path) -> None:
    """Write ``tree`` (plain types, tensors and numpy arrays) atomically to ``path`` with its digest. A failed write
    (a full disk: torch reports it as a ``RuntimeError`` of its zip writer) is an ``OSError`` naming ``path``; the
    previous file is kept."""
    path = Path(path)
    content = _encode(tree, "checkpoint")
    with files.replacing(path) as tmp, open(tmp, "wb") as f:  # a full disk or an interrupt leaves no partial file
        try:
            torch.save({"format": FORMAT, "sha256": digest(content), "content": content}, f)
            f.flush()
            os.fsync(f.fileno())
        except RuntimeError as e:  # torch's PytorchStreamWriter: "failed writing file ..." on ENOSPC and the like
            raise OSError(f"{path}: writing the checkpoint failed ({str(e).strip().splitlines()[0][:200]}); the "
                          "previous file is kept") from e


def load_checkpoint(path: str | Path) -> dict:
    """Read a checkpoint written by ``save_checkpoint``; ``CheckpointError`` naming the file when it is missing, not a
    checkpoint, holds anything but plain data (loading it would run code: refused, nothing runs), or its content
    does not match its digest (corrupt)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    if not zipfile.is_zipfile(path):
        raise CheckpointError(f"{path}: not a readable checkpoint (not a torch.save archive: truncated or foreign)")
    size = path.stat().st_size
    _check_archive(path, size)
    try:
        wrapper = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        lines = [ln.strip() for ln in str(e).splitlines() if "GLOBAL" in ln or "Unsupported" in ln]
        if lines:  # the restricted unpickler met a class or function: refuse, nothing was built or called
            raise CheckpointError(f"{path}: refused: it holds Python objects beyond plain data and tensors, and "
                                  f"loading them could run code ({lines[0]})") from e
        raise CheckpointError(f"{path}: not a readable checkpoint (corrupt pickle: {e})") from e
    except (RuntimeError, EOFError, OSError, ValueError, zipfile.BadZipFile, KeyError, TypeError) as e:
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(e).__name__}: {e})") from e
    if not isinstance(wrapper, dict) or "content" not in wrapper or "sha256" not in wrapper:
        raise CheckpointError(f"{path}: not a wildsim checkpoint (format {FORMAT}: no content and digest); "
                              f"older checkpoints stored Python objects and are refused")
    if wrapper.get("format") != FORMAT:
        raise CheckpointError(f"{path}: checkpoint format {wrapper.get('format')!r}, this wildsim reads {FORMAT}")
    _check_tree(wrapper["content"], path, size)
    if not isinstance(wrapper["content"], dict) or digest(wrapper["content"]) != wrapper["sha256"]:
        raise CheckpointError(f"{path}: corrupt: its content does not match the digest written with it")
    try:
        return _decode(wrapper["content"])
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"{path}: corrupt numpy entry ({type(e).__name__}: {e})") from e


def _check_archive(path: Path, size: int) -> None:
    """Before torch reads it: every entry of the zip archive stored uncompressed (``torch.save`` compresses nothing;
    a deflated entry could inflate to any size) and no bigger than the file itself."""
    try:
        with zipfile.ZipFile(path) as z:
            for info in z.infolist():
                packed = info.compress_type != zipfile.ZIP_STORED
                if packed or info.file_size > size:
                    why = "compressed" if packed else "larger than the file"
                    raise CheckpointError(f"{path}: not a torch.save archive (entry {info.filename[:80]!r} is {why})")
    except CheckpointError:
        raise
    except (zipfile.BadZipFile, OSError, ValueError, NotImplementedError) as e:
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(e).__name__}: {e})") from e


def _check_tree(tree, path: Path, size: int) -> None:
    """Before anything walks the tree recursively or copies a tensor: its depth and size within ``MAX_DEPTH`` and
    ``MAX_NODES`` (walked with a stack, not recursion), and its tensors contiguous, each within its storage, all
    together within ``MAX_TENSOR_RATIO`` times the file."""
    stack, nodes, claimed = [(tree, 1)], 0, 0
    while stack:
        obj, depth = stack.pop()
        nodes += 1
        if depth > MAX_DEPTH or nodes > MAX_NODES:
            raise CheckpointError(f"{path}: refused: its tree nests deeper than {MAX_DEPTH} or holds more than "
                                  f"{MAX_NODES:,} entries (a checkpoint of wildsim's is far smaller)")
        if isinstance(obj, dict):
            stack += [(v, depth + 1) for v in obj.values()]
            nodes += len(obj)
        elif isinstance(obj, list | tuple):
            stack += [(v, depth + 1) for v in obj]
        elif isinstance(obj, torch.Tensor):
            nbytes = obj.numel() * obj.element_size()
            if not obj.is_contiguous() or obj.storage_offset() * obj.element_size() + nbytes > \
                    obj.untyped_storage().nbytes():
                raise CheckpointError(f"{path}: refused: a tensor of shape {tuple(obj.shape)[:8]} is not a "
                                      "contiguous block of its storage (a forged stride or size)")
            claimed += nbytes
            if claimed > MAX_TENSOR_RATIO * size + (1 << 20):
                raise CheckpointError(f"{path}: refused: its tensors claim more than {MAX_TENSOR_RATIO} times the "
                                      f"file's {size:,} bytes")
