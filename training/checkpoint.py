"""Checkpoints: atomic writes, kind-checked loads, RNG capture, config round trip.

A checkpoint is a torch-saved dict. `save_checkpoint` stamps it with FORMAT and FORMAT_VERSION
and encodes numpy arrays as tagged tensors, so `load_checkpoint` can use torch's safe
`weights_only=True` unpickler. What the runner stores (see `OnPolicyRunner.checkpoint_payload`):

=============  ============================================================================
kind           "teacher" or "student"
model          state_dicts of the networks, by name ("actor_critic", "estimator", ...)
optimizer      the algorithm's optimizer states and adapted learning rate
normalizer     ObservationNormalizer.state_dict()
iteration      number of completed iterations; a resume continues at this index
rng            torch, numpy and python RNG states
config         the resolved config: dataclasses.asdict of the train config (and/or YAML text)
obs_sizes      the env's group sizes the networks were built for; num_actions likewise
extra          the caller's dict (e.g. curriculum levels)
=============  ============================================================================
"""
from __future__ import annotations

import dataclasses
import os
import random
import tempfile
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

FORMAT = "leeps_drake"
FORMAT_VERSION = 1
KINDS = ("teacher", "student")
_NDARRAY_TAG = "__ndarray__"
_UMASK = os.umask(0o022)  # read once (setting it is process-wide), and put back
os.umask(_UMASK)


def _encode(obj: Any) -> Any:
    """numpy arrays -> {tag: tensor}, numpy scalars -> python; containers recursively."""
    if isinstance(obj, np.ndarray):
        return {_NDARRAY_TAG: torch.from_numpy(np.ascontiguousarray(obj).copy())}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Mapping):
        return {k: _encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_encode(v) for v in obj)
    return obj


def _decode(obj: Any) -> Any:
    if isinstance(obj, dict):
        if set(obj) == {_NDARRAY_TAG}:
            return obj[_NDARRAY_TAG].numpy()
        return {k: _decode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_decode(v) for v in obj)
    return obj


def save_checkpoint(path: str | os.PathLike, payload: Mapping[str, Any]) -> Path:
    """Write payload (which names its "kind") to path atomically.

    The bytes go to a temporary file in the same directory, are fsynced, then os.replace()d over
    path, so a crash mid-write leaves the previous checkpoint intact and never a torn file.
    """
    path = Path(path)
    kind = payload.get("kind")
    if kind not in KINDS:
        raise ValueError(f"checkpoint payload kind {kind!r} is not one of {list(KINDS)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    data = _encode({**payload, "format": FORMAT, "format_version": FORMAT_VERSION})
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.fchmod(fd, 0o666 & ~_UMASK)  # as open() would create it (mkstemp makes it 0600)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(data, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    try:  # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:
        pass
    return path


def load_checkpoint(path: str | os.PathLike, expected_kind: str | tuple[str, ...]
                    ) -> dict[str, Any]:
    """The payload at path; a one-line ValueError if it is not a leeps_drake `expected_kind`
    (or one of several)."""
    kinds = (expected_kind,) if isinstance(expected_kind, str) else tuple(expected_kind)
    expected_kind = " or ".join(kinds)
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as e:  # a torn, foreign or non-torch file
        raise ValueError(f"{path} is not a leeps_drake {expected_kind} checkpoint (unreadable: "
                         f"{type(e).__name__})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not a leeps_drake {expected_kind} checkpoint (no "
                         f"{FORMAT!r} format stamp)")
    if data.get("kind") not in kinds:
        raise ValueError(f"{path} is not a leeps_drake {expected_kind} checkpoint (it holds a "
                         f"{data.get('kind')!r} checkpoint)")
    if data.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path} is not a leeps_drake {expected_kind} checkpoint of format "
                         f"version {FORMAT_VERSION} (it has {data.get('format_version')!r})")
    return _decode(data)


def rng_state() -> dict[str, Any]:
    """The torch, numpy (global) and python RNG states."""
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),
            "python": random.getstate()}


def set_rng_state(state: Mapping[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(tuple(state["numpy"]))
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))


def seed_everything(seed: int) -> None:
    """Seed torch, numpy's global RNG and python's random."""
    torch.manual_seed(seed)
    np.random.seed(seed)
    random.seed(seed)


def dataclass_from_dict(cls: type, data: Mapping[str, Any]):
    """Rebuild a (nested) config dataclass from dataclasses.asdict output; unknown keys fail."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names
    if unknown:
        raise ValueError(f"unknown {cls.__name__} fields {sorted(unknown)}; known: {sorted(names)}")
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _from_hint(hints[name], value)
    return cls(**kwargs)


def _from_hint(hint: Any, value: Any) -> Any:
    if value is None:
        return None
    if dataclasses.is_dataclass(hint):
        return dataclass_from_dict(hint, value)
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(hint):
            if dataclasses.is_dataclass(arg):
                return dataclass_from_dict(arg, value)
        return value
    if origin is list:
        (arg,) = typing.get_args(hint) or (Any,)
        return [_from_hint(arg, v) for v in value]
    return value
