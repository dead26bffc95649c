"""Small helpers shared by every command-line tool: one-line errors and argument types."""
from __future__ import annotations

import argparse
import ctypes
import functools
import os
import resource
import sys
from pathlib import Path

from tqdm import tqdm

from common.files import FileError
from common.lock import claim_folder, release_all

PROJECT_DIR = Path(__file__).resolve().parents[1]
"""The project's folder (where ``checkpoints/`` ships)."""

DEFAULT_MALLOC_ENV = "AVT_DEFAULT_MALLOC"
"""Set to 1 to leave glibc's malloc at its defaults (:func:`keep_freed_memory` does nothing)."""


def keep_freed_memory() -> bool:
    """Ask glibc's malloc to keep freed memory for reuse instead of handing it back to the system.

    With glibc's defaults a tensor of 128 KiB to 32 MiB is often mmap'd and unmapped again on every
    free (or the heap top trimmed), so each torch op on such tensors page-faults fresh zeroed
    memory: the view-uncertainty terms (a few hundred elementwise ops on (1024, 128) tensors per
    view) ran 2-5x slower and ``nbv.tune`` spent most of its time in the kernel
    (``python -m benchmarks.tune`` measures both ways). Called when this module is imported, i.e. by
    every command-line tool. The heap keeps its peak size afterwards (peak memory 3 % higher on a
    short nbv.run). Returns
    whether it applied: False off glibc, or with ``AVT_DEFAULT_MALLOC=1``.
    """
    if os.environ.get(DEFAULT_MALLOC_ENV) == "1":
        return False
    try:
        mallopt = ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):
        return False
    m_trim_threshold, m_top_pad, m_mmap_threshold = -1, -2, -3   # <malloc.h>
    settings = ((m_mmap_threshold, 32 << 20),   # glibc's maximum: larger blocks are always mmap'd
                (m_trim_threshold, 2 ** 31 - 1), (m_top_pad, 64 << 20))
    return all(mallopt(key, value) == 1 for key, value in settings)


MALLOC_TUNED = keep_freed_memory()


def shipped_path(relative: str) -> Path:
    """The default path of a file shipped in the project's folder (``checkpoints/cpu3d.pt``):
    ``relative`` itself where it exists from the working directory (the README's commands run in
    the project's folder), else the same path under the project's folder when it exists there, so
    the defaults also work from any other directory; else ``relative`` (whose error names it)."""
    path = Path(relative)
    if path.exists() or not (PROJECT_DIR / path).exists():
        return path
    return PROJECT_DIR / path


def fail(message: str, code: int = 2):
    """Print ``error: message`` (one line, no traceback) and exit."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(code)


def _close_progress_bars() -> None:
    """End the progress bars still open (an error raised inside a loop), so the error gets a line of its own."""
    for bar in list(getattr(tqdm, "_instances", ())):   # (tqdm's registry of open bars)
        bar.close()


def command(main):
    """Decorate a command line's ``main(argv)``: a ``FileError`` (a file that names itself, a folder in
    use) or an OS error (a full disk) ends it with one line, never a traceback; the folders it claimed
    (:func:`claim_output_folder`) are released when it returns, however it returns."""
    @functools.wraps(main)
    def run(argv=None):
        try:
            return main(argv)
        except FileError as exc:
            _close_progress_bars()
            fail(str(exc))
        except OSError as exc:
            _close_progress_bars()
            where = f"{exc.filename}: " if exc.filename else ""
            fail(f"{where}{exc.strerror or exc}")
        finally:
            release_all()
    return run


def _int_at_least(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"{value} must be >= {low}")
    return value


def positive_int(text: str) -> int:
    return _int_at_least(text, 1)


def nonnegative_int(text: str) -> int:
    return _int_at_least(text, 0)


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return value


def margin_arg(text: str) -> float:
    """A number in [0, 0.5] (a distance from the 0.5 occupancy threshold)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number in [0, 0.5]") from None
    if not 0.0 <= value <= 0.5:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number in [0, 0.5]")
    return value


def positive_int_list(text: str) -> list[int]:
    """Comma-separated integers >= 1 (``65536,8192``)."""
    return [positive_int(t) for t in text.split(",") if t.strip()]


def nonnegative_int_list(text: str) -> list[int]:
    """Comma-separated integers >= 0 (``0,4``)."""
    return [nonnegative_int(t) for t in text.split(",") if t.strip()]


def margin_list(text: str) -> list[float]:
    """Comma-separated numbers in [0, 0.5] (``0.1,0.2``)."""
    return [margin_arg(t) for t in text.split(",") if t.strip()]


def shard_arg(text: str) -> tuple[int, int]:
    """'I/N' with 0 <= I < N."""
    try:
        i, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not of the form I/N") from None
    if n < 1 or not 0 <= i < n:
        raise argparse.ArgumentTypeError(f"'{text}': need 0 <= I < N")
    return i, n


def add_ray_arg(parser, items: str, inputs: str) -> None:
    """``--ray ADDRESS`` on a batch job: its ``items`` (e.g. "episodes") as tasks on a Ray cluster
    (common.cluster), reading ``inputs`` (e.g. "--data and --checkpoint") from shared paths."""
    parser.add_argument("--ray", default=None, metavar="ADDRESS",
                        help=f"run the {items} on a Ray cluster (pip install -e .[ray]): auto (the cluster this machine "
                             "belongs to), local (start one here) or HOST:PORT; --workers actors of --threads CPUs each; "
                             f"every node reads {inputs} from the same paths (a shared file system); results come back "
                             "through Ray's object store and this process alone writes the output, so rows, resumes and "
                             "locks are a local run's")


def add_cluster_job_args(parser, items: str, inputs: str, dry_run: str) -> None:
    """The flags of a batch job that runs in one process here or on Ray: ``--workers`` (Ray actors),
    ``--threads``, ``--ray`` (:func:`add_ray_arg`) and ``--dry-run`` (``dry_run``: what it times and
    prints)."""
    parser.add_argument("--workers", type=positive_int, default=1, help="Ray actors with --ray (here: one process)")
    parser.add_argument("--threads", type=positive_int, help="torch and Dr.Jit threads per process (default: torch's)")
    add_ray_arg(parser, items, inputs)
    parser.add_argument("--dry-run", action="store_true", help=f"write nothing: {dry_run}")


def check_writable_dir(path: Path, flag: str) -> None:
    """Create ``path`` if needed; exit with a one-line error when it cannot be written."""
    if path.exists() and not path.is_dir():
        fail(f"{flag} {path}: not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(f"{flag} {path}: cannot create folder ({exc.strerror})")
    if not path.is_dir():
        fail(f"{flag} {path}: not a folder")
    if not os.access(path, os.W_OK | os.X_OK):
        fail(f"{flag} {path}: folder is not writable")


def claim_output_folder(path: Path, flag: str = "--out", part: str | None = None) -> None:
    """Create the output folder ``path`` (one-line errors as :func:`check_writable_dir`) and hold it as its
    only writer (of ``part`` of it, e.g. one shard) until the command returns (:mod:`common.lock`): a second
    process is refused."""
    check_writable_dir(path, flag)
    claim_folder(path, flag, part)


def peak_memory_mib() -> float:
    """Peak resident memory of this process so far (max RSS), MiB — what the benchmarks report."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
