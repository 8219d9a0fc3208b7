"""File-system checks on user-given paths, each a one-line :class:`~mike_ros.errors.UserError`.

Called before a path is opened, so that a bad path is refused with a reason instead of a traceback
(``open`` of a directory, a read-only directory), a hang (``open`` of a FIFO for reading blocks until a
writer appears) or a silently different file (matplotlib appends ``.png`` to a name without a suffix,
so ``--plot DIR`` wrote ``DIR.png``). Pure standard library: no rclpy, no numpy.
"""

import os
import stat

from mike_ros.errors import UserError


def require_regular_file(path, what="file"):
    """``path`` must be an existing regular file (or a symlink to one) that we may read; returns ``path``.

    ``os.stat`` never blocks, unlike ``open``: a FIFO, socket or device named ``x.mcap`` is refused
    here instead of hanging the reader until some writer opens the pipe."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise UserError(f"{what} {path} does not exist") from None
    except OSError as exc:
        raise UserError(f"cannot open {what} {path}: {exc.strerror}") from None
    if stat.S_ISDIR(st.st_mode):
        raise UserError(f"{what} {path} is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "something else")
        raise UserError(f"{what} {path} is not a regular file but {kind}; give a regular file")
    if not os.access(path, os.R_OK):
        raise UserError(f"cannot read {what} {path}: permission denied")
    return path


def ensure_dir(path, option):
    """Create directory ``path`` (and parents) if needed and check that we can write into it.

    ``option`` names the source of the path in the message (e.g. ``"--out"``)."""
    if not path:
        raise UserError(f"{option} is empty; give a directory")
    if os.path.exists(path) and not os.path.isdir(path):
        raise UserError(f"{option} {path} exists and is not a directory; give a directory")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{option} {path}: cannot create the directory ({exc.strerror}); give a writable "
                        f"directory") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise UserError(f"{option} {path}: the directory is not writable; give a writable directory")
    return path


def output_file_problem(path, suffix=None):
    """Why ``path`` cannot be written as a new or replaced file, or None: not a directory or special
    file, in an existing writable directory; with ``suffix`` (e.g. ``".png"``) it must end so, so that
    the file written is exactly the one named (matplotlib would add or infer a format otherwise)."""
    if not isinstance(path, str) or not path:
        return "is empty; give a file name"
    if os.path.isdir(path):
        return "is a directory; give a file name" + (f" such as {os.path.join(path, 'plot' + suffix)}" if suffix else "")
    if os.path.lexists(path) and not os.path.isfile(path):
        return "exists and is not a regular file"
    if suffix and not path.lower().endswith(suffix):
        return f"must end in {suffix}"
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        return f"is in directory {parent}, which does not exist; create it first"
    if not os.access(parent, os.W_OK | os.X_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        return "cannot be written (permission denied); give a writable path"
    return None


def check_output_file(path, option, suffix=None):
    """One-line UserError (naming ``option``) unless :func:`output_file_problem` finds nothing; returns ``path``."""
    why = output_file_problem(path, suffix)
    if why:
        raise UserError(f"{option} {path!r} {why}")
    return path


def write_error(path, option, exc):
    """The one-line UserError for an OSError met while writing ``path``."""
    return UserError(f"{option} {path}: cannot write the file ({exc.strerror or exc}); give a writable path")


def save_png(fig, path, option="--plot", dpi=120):
    """``fig.savefig`` as PNG at exactly ``path``; an OSError becomes one line naming ``option``."""
    try:
        fig.savefig(path, dpi=dpi, format="png")
    except OSError as exc:
        raise write_error(path, option, exc) from None
    return path
