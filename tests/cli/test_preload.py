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


WAITS = textwrap.dedent("""
    import os, threading
    from gi.cli.bake import wait_before_fork
    from gi.core.isolate import run_isolated
    gate = threading.Event()
    preload = threading.Thread(target=gate.wait, daemon=True)  # a preload that never ends
    preload.start()
    os.register_at_fork(before=lambda: wait_before_fork(preload))
    # a call that names its imports forks at once (waiting would hang here: the gate is shut)
    assert run_isolated(sum, [1, 2], imports=()) == 3
    # one that may import anything waits for the preload: no answer while the gate is shut
    answer = []
    other = threading.Thread(target=lambda: answer.append(run_isolated(sum, [3, 4])))
    other.start()
    other.join(0.5)
    assert not answer, "forked while the preload was importing"
    gate.set()
    other.join()
    assert answer == [7]
""")


def test_a_fork_waits_for_the_preload_unless_its_child_imports_nothing():
    r = subprocess.run([sys.executable, "-c", WAITS], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
