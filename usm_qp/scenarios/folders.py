"""Output folders that appear complete or not at all, with the user's normal permissions.

:func:`replacing_folder` yields a new folder next to the target, created with mode
0777 less the process umask (what ``mkdir`` gives, so other users and a web server can
read a result wherever the user's files are readable; ``tempfile.mkdtemp`` would give
0700). When the block ends the new folder takes the target's place:

* **Linux**: ``renameat2(RENAME_EXCHANGE)`` swaps the new and the old folder in one
  system call, so at every instant the target name is either the complete old folder or
  the complete new one; the old content, now under the temporary name, is then removed.
* **Elsewhere** (or a file system without the exchange): the old folder is renamed
  aside, the new one renamed into place, the old one removed. Between the two renames,
  a few microseconds, the target name is missing; neither folder is ever half-written.

A target that does not exist yet gets a plain ``rename``. Whatever fails inside the
block, the target keeps its old content (or stays absent) and the new folder is removed.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import secrets
import shutil
import sys
from pathlib import Path

from usm_qp.errors import ResultsError

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2  # linux/fs.h


def process_umask() -> int:
    """The process umask, read without changing it where the system says it
    (``/proc/self/status``, Linux >= 4.7)."""
    with contextlib.suppress(OSError, ValueError, StopIteration):
        status = Path("/proc/self/status").read_text().splitlines()
        return int(next(line for line in status if line.startswith("Umask:")).split()[1], 8)
    mask = os.umask(0o022)  # elsewhere: set and restore (not atomic with other threads)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode a new file gets from ``open``: 0666 less the umask."""
    return 0o666 & ~process_umask()


def _renameat2():
    """libc's ``renameat2`` (glibc >= 2.28), or None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        function = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                         ctypes.c_uint]
    function.restype = ctypes.c_int
    return function


def exchange(a: Path, b: Path) -> bool:
    """Swap the paths ``a`` and ``b`` atomically; False where the system or the file
    system cannot (then nothing changed)."""
    function = _renameat2()
    if function is None:
        return False
    if function(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EPERM):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _sibling(out: Path, tag: str) -> Path:
    """A new, empty folder ``.<name>.<tag><random>`` beside ``out`` (mode 0777 - umask)."""
    for _ in range(100):
        candidate = out.parent / f".{out.name}.{tag}{secrets.token_hex(4)}"
        try:
            candidate.mkdir(mode=0o777)
            return candidate
        except FileExistsError:
            continue
    raise ResultsError(f"{out}: cannot create a temporary folder beside it")


def _put_in_place(new: Path, out: Path, atomic: bool = True) -> None:
    """Move the complete folder ``new`` to ``out``, replacing an old ``out``."""
    if not out.exists():
        try:
            new.rename(out)
            return
        except OSError as e:  # someone created out meanwhile: replace it as below
            if e.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise
    if atomic and exchange(new, out):
        shutil.rmtree(new, ignore_errors=True)  # the old content, under the temporary name
        return
    aside = out.parent / f".{out.name}.old{secrets.token_hex(4)}"
    out.rename(aside)
    new.rename(out)
    shutil.rmtree(aside, ignore_errors=True)


@contextlib.contextmanager
def replacing_folder(out: str | Path, atomic: bool = True):
    """Yield a new folder beside ``out`` that then takes ``out``'s place (see the module
    docstring); ``atomic=False`` forces the rename-aside replacement (for tests)."""
    out = Path(out)
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise ResultsError(f"{out}: exists and is not a folder; give another output folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    new = _sibling(out, "")
    try:
        yield new
        _put_in_place(new, out, atomic)
    except BaseException:
        shutil.rmtree(new, ignore_errors=True)
        raise
