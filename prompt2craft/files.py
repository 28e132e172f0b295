"""Reading input files within a size limit, and writing output files safely.

Inputs (plans, answers, scenes, images, configs) are read by ``read_bounded``: opened without
blocking, checked on the open descriptor (a regular file, at most the limit) before a byte is
read, so a FIFO, a device such as ``/dev/zero`` or a huge file is refused at once.

Outputs are written by ``write_atomic``: one policy for every command and ``CraftResult.save``
(see ``docs/files-and-limits.md``). A file is written under a temporary name in its own folder
and renamed into place, so a failure leaves an existing file as it was; an existing regular file
is replaced (overwriting is allowed); a symbolic link, a folder, a FIFO or another special file
as the target is refused, never followed or written into; a missing folder is never created.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import uuid
from pathlib import Path

from prompt2craft.errors import ConfigurationError, Prompt2CraftError

MiB = 1024 * 1024

MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".stl", ".ply", ".off")
"""File suffixes read as meshes (a reference, a part mesh), never as a plan."""

MAX_PLAN_FILE_BYTES = 16 * MiB
"""Largest plan or LLM answer file the command line reads (``validate``, ``simulate``, …).

The format stage reads at most ``ParseLimits.max_bytes`` of it (``format.too_large``); this
bound only keeps a huge file from being read into memory first."""

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _kind(mode: int) -> str:
    """What a non-regular file is, in words."""
    return next((what for test, what in _KINDS if test(mode)), "not a regular file")


def check_target(target: Path) -> None:
    """Refuse a target that is a folder, a symlink or a special file, or whose folder is missing.

    Raises:
        ConfigurationError: what is wrong with the path and how to fix it.
    """
    target = Path(target)
    folder = target.parent
    try:
        info = os.lstat(target)
    except (FileNotFoundError, NotADirectoryError):  # the folder checks below say why
        info = None
    except OSError as error:  # e.g. a name too long
        raise ConfigurationError(f"cannot write {target}: {error.strerror or error}") from None
    if info is not None:
        if stat.S_ISLNK(info.st_mode):
            raise ConfigurationError(
                f"cannot write {target}: it is a symbolic link, and files are never written "
                f"through one; remove the link or choose another path"
            )
        if stat.S_ISDIR(info.st_mode):
            example = target / ("output" + (target.suffix or ".png"))
            raise ConfigurationError(
                f"cannot write {target}: it is a folder; give a file name inside it, such as "
                f"{example}"
            )
        if not stat.S_ISREG(info.st_mode):
            raise ConfigurationError(
                f"cannot write {target}: it is {_kind(info.st_mode)}, not a regular file; "
                f"choose another path"
            )
    if not folder.exists():
        raise ConfigurationError(
            f"cannot write {target}: the folder {folder} does not exist; create it first "
            f"(mkdir -p {folder}) or choose another path (folders are never created silently)"
        )
    if not folder.is_dir():
        raise ConfigurationError(f"cannot write {target}: {folder} is a file, not a folder")


def _write_all(descriptor: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        written = os.write(descriptor, view[: 1 << 24])
        if written <= 0:  # pragma: no cover - os.write raises rather than return 0 on a file
            raise OSError(errno.EIO, "short write")
        view = view[written:]


def write_atomic(files: dict[Path, bytes]) -> None:
    """Write every file under a temporary name in its folder, then rename them into place.

    An existing regular file is replaced (never written into), so a failure leaves it as it was.
    A symlink, folder or special file as a target, or a missing folder, is refused before
    anything is written (``check_target``); the rename replaces a link swapped in meanwhile
    instead of following it.

    Raises:
        ConfigurationError: a target is not writable (see ``check_target``), or the write failed
            (permissions, a full disk); no temporary file is left behind.
    """
    files = {Path(target): data for target, data in files.items()}
    for target in files:
        check_target(target)
    written: list[tuple[Path, Path]] = []
    current = next(iter(files), Path("."))
    try:
        for target, data in files.items():
            current = target
            temporary = target.with_name(f".{target.name}.{uuid.uuid4().hex[:8]}.tmp")
            flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
            descriptor = os.open(temporary, flags, 0o666)
            written.append((temporary, target))
            try:
                _write_all(descriptor, data)
            finally:
                os.close(descriptor)
        for temporary, target in written:
            current = target
            os.replace(temporary, target)
    except BaseException as error:
        for temporary, _ in written:
            with contextlib.suppress(OSError):  # the folder vanished or became read-only
                temporary.unlink(missing_ok=True)
        if isinstance(error, OSError):
            if error.errno in (errno.ENOSPC, errno.EDQUOT):
                hint = "free some space or choose another folder"
            else:
                hint = "choose a folder you can write to (check its permissions and free space)"
            raise ConfigurationError(
                f"cannot write {current}: {error.strerror or error}; {hint}"
            ) from error
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write one UTF-8 text file atomically (see ``write_atomic``); returns its path."""
    target = Path(path)
    write_atomic({target: text.encode("utf-8")})
    return target


def read_bounded(
    path: str | os.PathLike[str],
    limit_bytes: int,
    what: str = "file",
    *,
    error: type[Prompt2CraftError] = ConfigurationError,
) -> bytes:
    """Read a regular file of at most ``limit_bytes``, checking the size before reading.

    The file is opened non-blocking and checked on its descriptor (``fstat``), so a FIFO, a
    device such as ``/dev/zero`` or a folder is refused at once instead of blocking or filling
    memory, and a file over the limit is refused before any byte is read. A symlink to a regular
    file is read (inputs may be links).

    Args:
        path: The file.
        limit_bytes: Largest size accepted.
        what: What the file is, for messages (``"scene file"``).
        error: The exception class raised (``SceneError``, ``ImageError``, …).

    Raises:
        ConfigurationError (or ``error``): missing, unreadable, not a regular file, or larger
            than the limit; the message names the file and the limit.
    """
    source = Path(path)
    name = repr(str(source))
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        descriptor = os.open(source, flags)
    except FileNotFoundError:
        raise error(f"cannot read {what} {name}: the file does not exist") from None
    except IsADirectoryError:
        raise error(f"cannot read {what} {name}: it is a folder; give the path of a file") from None
    except OSError as problem:
        raise error(f"cannot read {what} {name}: {problem.strerror or problem}") from None
    try:
        info = os.fstat(descriptor)
        if not stat.S_ISREG(info.st_mode):
            raise error(
                f"cannot read {what} {name}: it is {_kind(info.st_mode)}, not a regular file; "
                f"give the path of a file"
            )
        if info.st_size > limit_bytes:
            raise error(
                f"{what} {name} is {info.st_size:,} bytes, more than the limit of "
                f"{limit_bytes:,} bytes ({limit_bytes / MiB:g} MiB); it was not read"
            )
        chunks: list[bytes] = []
        size = 0
        while size <= limit_bytes:
            chunk = os.read(descriptor, min(1 << 20, limit_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as problem:
        raise error(f"cannot read {what} {name}: {problem.strerror or problem}") from None
    finally:
        os.close(descriptor)
    if size > limit_bytes:
        raise error(f"{what} {name} grew past the limit of {limit_bytes:,} bytes while read")
    return b"".join(chunks)


def not_a_file(path: str | os.PathLike[str]) -> str | None:
    """Why ``path`` is not a regular file to read, in words (None: it is one; a symlink to a
    regular file is one): ``"no such file"``, ``"a FIFO (named pipe), not a regular file"``,
    ``"a character device, not a regular file"`` (``/dev/zero``), ``"a folder, not a regular
    file"``. Nothing is opened, so a FIFO never blocks."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        return "no such file"
    except NotADirectoryError:
        return "no such file (a part of its path is a file, not a folder)"
    except OSError as error:
        return f"cannot be read ({error.strerror or error})"
    if stat.S_ISREG(info.st_mode):
        return None
    return f"{_kind(info.st_mode)}, not a regular file"


MAX_TOML_KEY_DEPTH = 64
"""The most parts of a dotted TOML key (``a.b.c`` has 3) or table header a config may have.

``tomllib`` takes time quadratic in a dotted key's parts (a 32 KB key inside the config size
limit took 13 s and 4 GB), so ``check_toml_keys`` refuses deeper keys before parsing."""


def check_toml_keys(
    text: str,
    what: str = "TOML file",
    *,
    max_depth: int = MAX_TOML_KEY_DEPTH,
    error: type[Prompt2CraftError] = ConfigurationError,
) -> None:
    """Refuse TOML whose dotted keys or table headers have more than ``max_depth`` parts, in one
    linear pass before ``tomllib`` parses it (dots inside strings and comments do not count).

    Raises:
        ConfigurationError (or ``error``): the line of the first key too deep, and the limit.
    """
    dots = 0
    line = 1
    index = 0
    size = len(text)
    while index < size:
        char = text[index]
        if char == "\n":
            line += 1
            dots = 0
        elif char == "#":  # a comment, to the end of the line
            end = text.find("\n", index)
            index = size if end < 0 else end
            continue
        elif char in "\"'":
            fence = char * 3
            if text.startswith(fence, index):  # a multi-line string
                end = text.find(fence, index + 3)
                while end >= 0 and char == '"' and _escaped(text, end):
                    end = text.find(fence, end + 1)
                end = size if end < 0 else end + 3
                while end < size and text[end] == char:  # up to two quotes end the string
                    end += 1
            else:
                end = index + 1
                while end < size and text[end] != char and text[end] != "\n":
                    end += 2 if char == '"' and text[end] == "\\" else 1
                end = min(size, end + 1)
            line += text.count("\n", index, end)
            index = end
            continue
        elif char == ".":
            dots += 1
            if dots >= max_depth:
                raise error(
                    f"cannot read the {what}: line {line} has a dotted key (or table header) of "
                    f"more than {max_depth} parts, the limit; nest fewer tables"
                )
        elif char in "=,{}[]":
            dots = 0
        index += 1


def _escaped(text: str, index: int) -> bool:
    """Whether the character at ``index`` follows an odd number of backslashes."""
    count = 0
    while index - count - 1 >= 0 and text[index - count - 1] == "\\":
        count += 1
    return count % 2 == 1
