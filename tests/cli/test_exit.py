"""gi-bake and gi-view leave without the interpreter's teardown (gi_entry._leave): what that
must keep of an ordinary exit."""

import subprocess
import sys
import textwrap


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=60)


def test_the_status_the_atexit_handlers_and_the_buffered_output_are_kept(tmp_path):
    mark = tmp_path / "atexit"
    r = _run(f"""
        import atexit, sys
        import gi_entry
        atexit.register(lambda: open({str(mark)!r}, "w").write("ran"))
        sys.stdout.write("x" * 100000)  # buffered: no newline, a pipe
        sys.stderr.write("last words")
        gi_entry._leave(3)
    """)
    assert r.returncode == 3
    assert r.stdout == "x" * 100000 and r.stderr == "last words"
    assert mark.read_text() == "ran"


def test_a_thread_that_is_not_a_daemon_is_waited_for(tmp_path):
    mark = tmp_path / "thread"
    r = _run(f"""
        import threading, time
        import gi_entry
        def work():
            time.sleep(0.3)
            open({str(mark)!r}, "w").write("done")
        threading.Thread(target=work).start()
        gi_entry._leave(0)
    """)
    assert r.returncode == 0, r.stderr
    assert mark.read_text() == "done"
