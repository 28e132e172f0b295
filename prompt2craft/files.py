"""Writing output files safely: atomically (temporary file + rename), never through a symlink."""

from __future__ import annotations

import os
import stat
import uuid
from pathlib import Path

from prompt2craft.errors import ConfigurationError


def check_target(target: Path) -> None:
    """Refuse a target that is a folder, a symlink or a special file, or whose folder is missing.

    Raises:
        ConfigurationError: what is wrong with the path and how to fix it.
    """
    folder = target.parent
    if target.is_symlink():
        raise ConfigurationError(
            f"cannot write {target}: it is a symbolic link, and files are never written through "
            f"one; remove the link or choose another path"
        )
    if target.is_dir():
        raise ConfigurationError(
            f"{target} is a folder; give a file name inside it, such as {target / 'craft.glb'}"
        )
    if target.exists() and not target.is_file():
        raise ConfigurationError(
            f"cannot write {target}: it is a special file (a FIFO, socket or device), not a "
            f"regular file; choose another path"
        )
    if not folder.exists():
        raise ConfigurationError(
            f"cannot write {target}: the folder {folder} does not exist; create it first "
            f"(mkdir -p {folder}) or choose another path"
        )
    if not folder.is_dir():
        raise ConfigurationError(f"cannot write {target}: {folder} is a file, not a folder")


def write_atomic(files: dict[Path, bytes]) -> None:
    """Write every file under a temporary name in its folder, then rename them into place.

    An existing file is replaced (never written into), so a failure leaves it as it was.

    Raises:
        ConfigurationError: a target is not writable (see ``check_target``), or the write failed
            (permissions, a full disk); no temporary file is left behind.
    """
    for target in files:
        check_target(target)
    written: list[tuple[Path, Path]] = []
    try:
        for target, data in files.items():
            temporary = target.with_name(f".{target.name}.{uuid.uuid4().hex[:8]}.tmp")
            descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            written.append((temporary, target))
            with os.fdopen(descriptor, "wb") as handle:
                handle.write(data)
        for temporary, target in written:
            os.replace(temporary, target)
    except BaseException as error:
        for temporary, _ in written:
            temporary.unlink(missing_ok=True)
        if isinstance(error, OSError):
            target = next(iter(files))
            raise ConfigurationError(
                f"cannot write {target}: {error.strerror or error}; choose a folder you can "
                "write to (check its permissions and free space)"
            ) from error
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write one UTF-8 text file atomically (see ``write_atomic``); returns its path."""
    target = Path(path)
    write_atomic({target: text.encode("utf-8")})
    return target


def read_bounded(path: str | os.PathLike[str], limit_bytes: int, what: str = "file") -> bytes:
    """Read a regular file of at most ``limit_bytes``, checking the size before reading.

    Raises:
        ConfigurationError: missing, not a regular file (a FIFO or device is refused without
            blocking), or larger than the limit.
    """
    source = Path(path)
    try:
        descriptor = os.open(source, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as error:
        raise ConfigurationError(
            f"cannot read {what} {str(source)!r}: {error.strerror or error}"
        ) from None
    with os.fdopen(descriptor, "rb") as handle:
        info = os.fstat(handle.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise ConfigurationError(
                f"cannot read {what} {str(source)!r}: it is not a regular file (a folder, FIFO "
                f"or device); give the path of a file"
            )
        if info.st_size > limit_bytes:
            raise ConfigurationError(
                f"{what} {str(source)!r} is {info.st_size:,} bytes, more than the limit of "
                f"{limit_bytes:,} bytes"
            )
        data = handle.read(limit_bytes + 1)
    if len(data) > limit_bytes:
        raise ConfigurationError(f"{what} {str(source)!r} grew past {limit_bytes:,} bytes")
    return data
