"""A run's input files sent by value with its work units (docs/scale.md, "What travels").

A worker of a stateless executor (Ray) may run on a node that does not have the driver's
files. :func:`with_inputs` adds the bytes of the settings' ``spec``, ``world`` and
``weights`` files to the settings (``TrainConfig.to_json()``) under :data:`KEY`; on the
worker, :func:`resolved` writes each file once into a cache folder named by its SHA-256
(``$TMPDIR/tltlc-inputs-<uid>/<sha256>/<file name>``) and returns the settings with the
paths pointing there. The task compiled from the copies is the one compiled from the
originals (the same bytes; the file name is kept, so messages read the same).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any

from ..artifacts import write_atomic

KEY = "inputs"
FILES = ("spec", "world", "weights")


def with_inputs(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` with the bytes of its input files (as Latin-1 text: any bytes travel
    through JSON-like serializers unchanged)."""
    inputs = {}
    for key in FILES:
        path = settings.get(key)
        if path:
            data = Path(path).read_bytes()
            inputs[key] = {"name": Path(path).name, "sha256": hashlib.sha256(data).hexdigest(),
                           "bytes": data.decode("latin-1")}
    return {**settings, KEY: inputs}


def cache_dir() -> Path:
    return Path(tempfile.gettempdir()) / f"tltlc-inputs-{os.getuid()}"


def resolved(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` as ``TrainConfig`` takes them: without :data:`KEY`, and, where it was
    there, with the paths of local copies of the files it carried."""
    inputs = settings.get(KEY)
    if inputs is None:
        return settings
    out = {k: v for k, v in settings.items() if k != KEY}
    for key, item in inputs.items():
        data = item["bytes"].encode("latin-1")
        sha = hashlib.sha256(data).hexdigest()
        if sha != item["sha256"]:   # pragma: no cover - a transport that changed the bytes
            raise ValueError(f"the {key} file {item['name']!r} arrived damaged")
        path = cache_dir() / sha / Path(item["name"]).name
        if not path.exists() or path.read_bytes() != data:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(path, data)
        out[key] = str(path)
    return out
