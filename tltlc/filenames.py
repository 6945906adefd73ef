"""Names from input files turned into file names, and output paths kept in their folder.

A name that comes from an input file (a world's ``name``, a spec or world file's stem) must
never choose where tltlc writes: ``name: ../../escaped`` must not write outside ``build/``.
:func:`safe_filename` is the one function that turns such a name into a single path
component, and :func:`path_under` joins it to the folder it was meant for and checks that
the result stays there (after resolving ``..`` and symbolic links).

The rules (docs/security.md):

- letters and digits (Unicode, after NFC normalization), ``-``, ``_`` and ``.`` are kept;
  every other character (``/``, ``\\``, ``:``, NUL, control characters, spaces, symbols)
  becomes ``_``, and runs of ``_`` collapse to one;
- leading ``.``, ``-`` and ``_`` are removed (no hidden files, no ``.``/``..``, nothing
  that reads as a command-line option), and trailing ``.`` and ``_``;
- names Windows reserves for devices (``CON``, ``NUL.txt``, ``COM1``, ...) get a ``_``
  after the part before the first dot;
- a name over :data:`MAX_BYTES` bytes of UTF-8 is cut and gets ``-`` and 8 hex digits of
  the original's sha256, so two long names that share a beginning stay apart;
- a name with nothing usable left is an error that says to pass the output path instead.
"""

from __future__ import annotations

import hashlib
import os
import re
import unicodedata
from pathlib import Path

from .errors import ArtifactError

MAX_BYTES = 80  # far below every file system's 255-byte limit, with room for a suffix
_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(10)),
             *(f"LPT{i}" for i in range(10))}
_RUNS = re.compile(r"_{2,}")


def _keep(ch: str) -> bool:
    return ch.isalnum() or ch in "-_."


def safe_filename(name: str, *, what: str, hint: str) -> str:
    """``name`` as one safe path component (the rules above).

    ``what`` says where the name came from and ``hint`` how to avoid it, both for the
    error raised when nothing usable is left (e.g. ``name: "..."``)."""
    text = unicodedata.normalize("NFC", str(name))
    out = _RUNS.sub("_", "".join(ch if _keep(ch) else "_" for ch in text))
    out = out.lstrip("._-").rstrip("._")
    if not out:
        raise ArtifactError(f"{what} {_shown(name)} gives no usable file name", hint=hint)
    stem, dot, rest = out.partition(".")
    if stem.upper() in _RESERVED:
        out = f"{stem}_{dot}{rest}"
    if len(out.encode("utf-8")) > MAX_BYTES:
        digest = hashlib.sha256(str(name).encode("utf-8", "surrogatepass")).hexdigest()[:8]
        cut = out.encode("utf-8")[: MAX_BYTES - 9].decode("utf-8", "ignore").rstrip("._-")
        out = f"{cut}-{digest}"
    return out


def _shown(name: str, limit: int = 60) -> str:
    r = repr(str(name))
    return r if len(r) <= limit else r[: limit - 4] + "...'"


def path_under(folder: str | Path, filename: str) -> Path:
    """``folder / filename``, checked to stay inside ``folder`` once resolved.

    ``filename`` should come from :func:`safe_filename`; the check is the second line of
    defence, and also refuses a ``filename`` that is a symbolic link out of ``folder``."""
    base = Path(folder)
    target = base / filename
    if Path(filename).name != filename or filename in ("", ".", ".."):
        raise ArtifactError(f"{_shown(filename)} is not a plain file name",
                            hint="report this: the name should have been made safe")
    root = os.path.realpath(base)
    real = os.path.realpath(target)
    if os.path.commonpath([root, real]) != root or real == root:
        raise ArtifactError(f"{target}: resolves outside {base}/ (to {real})",
                            hint="remove the symbolic link, or pass the output path explicitly")
    return target


NAME_MAX = 255     # bytes in one path component (Linux, macOS, Windows' NTFS in UTF-16 units)
PATH_MAX = 4095    # bytes in a whole path (Linux's PATH_MAX less its NUL)


def check_output_arg(value: str, option: str = "-o") -> str:
    """An output path given on the command line (``-o``, ``--out``), checked before any
    work: not empty (which would silently mean the working folder), no NUL byte, no name
    longer than :data:`NAME_MAX` bytes and at most :data:`PATH_MAX` bytes in all; returns
    it unchanged. ``-`` (stdout, where a command takes it) is the caller's to handle."""
    if value == "" or not value.strip():
        raise ArtifactError(f"{option} {value!r}: an empty output path",
                            hint=f"give {option} a file or folder name (. for the working "
                            "folder)")
    if "\x00" in value:
        raise ArtifactError(f"{option} {_shown(value)}: the path contains a NUL byte",
                            hint="choose another output path")
    raw = os.fsencode(value)
    longest = max((len(part) for part in raw.split(b"/")), default=0)
    if longest > NAME_MAX or len(raw) > PATH_MAX:
        what = (f"a name of {longest} bytes (at most {NAME_MAX})" if longest > NAME_MAX
                else f"{len(raw)} bytes (at most {PATH_MAX})")
        raise ArtifactError(f"{option} {_shown(value)}: the output path is too long ({what})",
                            hint="choose a shorter output path")
    return value
