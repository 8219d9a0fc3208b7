"""Progress bars for long runs (tqdm on stderr, with rate and ETA), silent when stderr is not a terminal or
``quiet`` is given, so logs, pipes and tests see nothing."""

import sys


class _Silent:
    def update(self, n=1):
        pass

    def set_postfix_str(self, s):
        pass

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def enabled(quiet=False, stream=None):
    stream = stream or sys.stderr
    if quiet:
        return False
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def bar(total=None, desc=None, unit="it", quiet=False):
    """A tqdm bar on stderr (context manager with ``update(n)``), or a silent stand-in."""
    if not enabled(quiet):
        return _Silent()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True)
