"""The one loader of our document files (a machine's JSON, a room's ``.room``): read the bytes,
or refuse in one line naming the file and the reason."""

from __future__ import annotations

from pathlib import Path


def read_document(path: str | Path, kind: str, error: type[ValueError]) -> tuple[bytes, str]:
    """The bytes of the ``kind`` file at ``path`` and its name for messages; ``error`` if it
    cannot be read."""
    p = Path(path)
    try:
        return p.read_bytes(), str(p)
    except OSError as exc:
        raise error(f"{p}: cannot read {kind} file ({exc.strerror})") from None
