"""``tendonvib`` commands run in the test's own process: :func:`tendonvib.cli.main` with its
stdout and stderr captured, in the shape of :func:`lab_recordings.run_cli`'s result.

The same parser, pipeline and error handling as the console script (``console()`` only adds
the exit), without the second or so a new interpreter spends importing numpy, scipy and
tendonvib: for bad-input variants and library checks. The tests that need the real
process (its exit code, the separation of stdout and stderr) keep ``run_cli``.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import tempfile
from pathlib import Path

from tendonvib.cli import main


def run_main(args: list, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """``tendonvib ARGS`` through ``main()`` in this process, in the working folder ``cwd``.

    Parameters
    ----------
    args : list
        The command's arguments (paths are converted to strings).
    cwd : Path, optional
        The working folder during the command (relative paths are read from it).

    Returns
    -------
    subprocess.CompletedProcess
        Its exit code (argparse's too), stdout and stderr. The command must leave nothing in
        the temporary folder, as ``run_cli`` checks of a subprocess.
    """
    args = [str(a) for a in args]
    temp = tempfile.gettempdir()
    before = set(os.listdir(temp))
    out, err = io.StringIO(), io.StringIO()
    with contextlib.chdir(cwd or os.getcwd()), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(args)
        except SystemExit as exc:  # argparse's own refusals
            code = exc.code if isinstance(exc.code, int) else 2
    left = sorted(set(os.listdir(temp)) - before)
    assert not left, f"the command left {left} in the temporary folder"
    return subprocess.CompletedProcess(["tendonvib", *args], code, out.getvalue(), err.getvalue())
