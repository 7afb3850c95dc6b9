"""The JSON sidecars of the networks: what a ``.pt`` file of tensors needs to be rebuilt and trusted.

A network is saved as two files: the weights (``torch.save`` of a state dict, loaded with
``weights_only=True``) and a JSON sidecar beside it. There are two kinds:

* **behaviour models** (``LIB/models/a-b.pt``, ``LIB/models/shared.pt``, the shipped
  ``shared-prior.pt``): sidecar ``a-b.json`` (the weights' suffix replaced), schema
  ``{"format": "inspectlang-behaviour-model", "version": 1, "weights": "a-b.pt",
  "sha256": ..., "spec": {ModelSpec fields}, "training": {...}}``. ``training`` holds the
  figures of the training run, its ``config`` and the ``fingerprint`` that says whether the
  model is up to date with its labels and settings.
* **attribution networks** (``stdlib/models/attribution.pt``): sidecar ``attribution.pt.json``
  (``.json`` appended), schema ``{"format": "inspectlang-attribution", "version": 1,
  "spec": {NetSpec fields}, ...training metadata}``.

Readers raise ModelError naming the file, with a hint to retrain.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable

from inspectlang.errors import ModelError
from inspectlang.fileio import write_atomic

BEHAVIOUR_FORMAT = "inspectlang-behaviour-model"
BEHAVIOUR_VERSION = 1
ATTRIBUTION_FORMAT = "inspectlang-attribution"
ATTRIBUTION_VERSION = 1
RETRAIN_HINT = "retrain with `inspectlang train LIB`"


# --- behaviour models ---------------------------------------------------------------------------


def behaviour_path(path: str | os.PathLike) -> Path:
    """The sidecar of a behaviour model's weights: ``models/1-2.pt`` -> ``models/1-2.json``."""
    return Path(path).with_suffix(".json")


def write_behaviour(path: str | os.PathLike, *, sha256: str, spec: dict, training: dict) -> Path:
    """Write the sidecar of the weights at ``path`` (their checksum, spec and training record)
    atomically; returns the sidecar's path."""
    path = Path(path)
    meta = {"format": BEHAVIOUR_FORMAT, "version": BEHAVIOUR_VERSION, "weights": path.name,
            "sha256": sha256, "spec": spec, "training": training}
    target = behaviour_path(path)
    write_atomic(target, json.dumps(meta, indent=2))
    return target


def read_behaviour(path: str | os.PathLike) -> dict:
    """The checked sidecar of the behaviour model at ``path`` (a dict with a ``spec`` dict);
    ModelError naming the model when it is missing, not JSON, or of another format or version."""
    path = Path(path)
    meta_file = behaviour_path(path)
    try:
        meta = json.loads(meta_file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelError(f"model metadata {meta_file.name} is missing", file=str(path),
                         hint="run `inspectlang train LIB` to create the model") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelError(f"model metadata {meta_file.name} is not valid JSON ({err})",
                         file=str(path), hint=RETRAIN_HINT) from None
    if not isinstance(meta, dict) or meta.get("format") != BEHAVIOUR_FORMAT:
        raise ModelError(f"{meta_file.name} is not an inspectlang behaviour model", file=str(path))
    if meta.get("version") != BEHAVIOUR_VERSION:
        raise ModelError(f"model format version {meta.get('version')!r} is not supported "
                         f"(this build reads version {BEHAVIOUR_VERSION})", file=str(path),
                         hint=RETRAIN_HINT)
    if not isinstance(meta.get("spec"), dict):
        raise ModelError("model metadata has no `spec`", file=str(path))
    return meta


def training_fingerprint(path: str | os.PathLike) -> str | None:
    """The ``training.fingerprint`` recorded beside the model at ``path``; None when the
    sidecar is missing or unreadable (the model then counts as out of date)."""
    try:
        meta = json.loads(behaviour_path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    training = meta.get("training", {}) if isinstance(meta, dict) else None
    return training.get("fingerprint") if isinstance(training, dict) else None


# --- attribution networks -----------------------------------------------------------------------


def attribution_path(path: str | os.PathLike) -> Path:
    """The sidecar of an attribution network: ``attribution.pt`` -> ``attribution.pt.json``."""
    path = Path(path)
    return path.with_name(path.name + ".json")


def write_attribution(path: str | os.PathLike, spec: dict, meta: dict) -> Path:
    """Write the sidecar of the network at ``path`` (its spec and training metadata)
    atomically; returns the sidecar's path."""
    target = attribution_path(path)
    sidecar = {"format": ATTRIBUTION_FORMAT, "version": ATTRIBUTION_VERSION, "spec": spec, **meta}
    write_atomic(target, json.dumps(sidecar, indent=2) + "\n")
    return target


def read_attribution(path: str | os.PathLike, parse_spec: Callable[[object], object]):
    """(metadata dict, ``parse_spec(metadata["spec"])``) of the network at ``path``.

    ModelError when the sidecar is missing (naming the network) or is not a version-1
    attribution sidecar, or ``parse_spec`` raises ValueError, KeyError or TypeError
    (naming the sidecar and the reason).
    """
    path = Path(path)
    side = attribution_path(path)
    if not side.is_file():
        raise ModelError(f"metadata file {side.name} is missing beside the network", file=str(path),
                         hint="keep the .json sidecar written with the network next to it")
    hint = "retrain the network; the sidecar was not written by inspectlang"
    try:
        meta = json.loads(side.read_text(encoding="utf-8"))
        if not isinstance(meta, dict):
            raise ValueError(f"the sidecar holds {type(meta).__name__}, not a JSON object")
        if meta.get("format") != ATTRIBUTION_FORMAT:
            raise ValueError(f"format is {meta.get('format')!r}, expected {ATTRIBUTION_FORMAT!r}")
        if meta.get("version") != ATTRIBUTION_VERSION:
            raise ValueError(f"version {meta.get('version')!r} is not {ATTRIBUTION_VERSION}")
        spec = parse_spec(meta.get("spec"))
    except RecursionError:
        raise ModelError("bad network metadata: nested too deeply to read", file=str(side),
                         hint=hint) from None
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as err:
        raise ModelError(f"bad network metadata: {err}", file=str(side), hint=hint) from None
    return meta, spec
