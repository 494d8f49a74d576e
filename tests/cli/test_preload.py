"""gi-bake imports scipy on a thread beside the bake (gi.cli.bake.preload_scipy): a process
forked meanwhile (gi.core.isolate's xatlas children) must not inherit a half-imported module
whose lock belongs to a thread it does not have."""

import subprocess
import sys
import textwrap

CHILD = textwrap.dedent("""
    import os, sys
    from gi.cli.bake import preload_scipy
    assert "scipy.ndimage" not in sys.modules
    preload_scipy()
    pid = os.fork()  # at once: the thread is still importing (scipy.ndimage takes ~0.2 s)
    if pid == 0:
        import scipy.ndimage  # hangs if the fork inherited its lock mid-import
        os._exit(0)
    _, status = os.waitpid(pid, 0)
    sys.exit(os.waitstatus_to_exitcode(status))
""")


def test_a_fork_while_scipy_is_preloaded_can_import_it():
    r = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
