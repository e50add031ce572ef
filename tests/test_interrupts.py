"""A Ctrl-C never lands inside numba's compiler or a finaliser: it is held and raised at the next frame.

Each case runs in a fresh interpreter with an empty numba cache, so the compile it interrupts really happens.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from .conftest import ROOT, ctrl_c_reaches

#: a thread that sends this process SIGINT once the main thread has held numba's compiler lock (it is compiling)
#: for ``{after}`` seconds
_CTRL_C_WHILE_COMPILING = """
import os, re, signal, threading, time
import numba.core.compiler_lock as cl

def _ctrl_c_once_compiling():
    main, since = threading.main_thread().ident, None
    while True:
        owner = re.search(r"owner=(\\d+)", repr(cl.global_compiler_lock._lock))
        if owner and int(owner.group(1)) == main:
            since = since or time.monotonic()
            if time.monotonic() - since >= {after}:
                os.kill(os.getpid(), signal.SIGINT)
                return
        time.sleep(0.0002)

threading.Thread(target=_ctrl_c_once_compiling, daemon=True).start()
"""


def _python(tmp_path: Path, *parts: str, args: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """The script made of ``parts`` (each dedented) in a fresh interpreter with an empty numba cache."""
    code = "\n".join(textwrap.dedent(part) for part in parts)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=300, preexec_fn=ctrl_c_reaches)


def test_a_ctrl_c_while_numba_compiles_lets_the_compile_finish_and_is_raised_at_the_next_check(tmp_path):
    r = _python(tmp_path, """
        import numpy as np
        from sort3d_viz import interrupts
        from tracker import pair_kernels
        interrupts.install()
        """, _CTRL_C_WHILE_COMPILING.format(after=0), """
        a, b = np.array([[0.0, 0.0, 2.0, 4.0], [1.0, 1.0, 3.0, 5.0]]), np.array([[0.5, 0.0, 2.5, 4.0]])
        iou, _ = pair_kernels.iou_block(a, b, 0.0, False)
        same = np.allclose(iou, pair_kernels.iou_block_reference(a, b, 0.0, False)[0], rtol=1e-9, atol=0)
        print("compiled", "equal" if same else "different", "held" if interrupts._held else "not held")
        try:
            interrupts.check()
        except KeyboardInterrupt:
            print("raised at the check")
        """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == ["compiled equal held", "raised at the check"]
    assert r.stderr == ""


def test_an_interrupt_raised_in_a_finaliser_is_held_unprinted_and_other_errors_there_still_print(tmp_path):
    r = _python(tmp_path, """
        import gc
        from sort3d_viz import interrupts
        interrupts.install()
        class Interrupted:
            def __del__(self):
                raise KeyboardInterrupt
        class Broken:
            def __del__(self):
                raise ValueError("a finaliser's own error")
        Interrupted(); Broken(); gc.collect()
        try:
            interrupts.check()
        except KeyboardInterrupt:
            print("raised at the check")
        interrupts.check()  # once only
        print("then none")
        """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == ["raised at the check", "then none"]
    assert "KeyboardInterrupt" not in r.stderr and "ValueError: a finaliser's own error" in r.stderr


def test_a_ctrl_c_during_a_fresh_installs_first_compile_ends_the_run_as_interrupted(tmp_path):
    """What a user pressing Ctrl-C in the first seconds of a first run gets: exit 130, one line, and a readable
    ``.interrupted`` recording. Before, about one such run in four here went wrong: an "Exception ignored"
    traceback and the run went on to the end (exit 0), or numba's RuntimeError, exit 1 and a ``.partial`` left."""
    out = tmp_path / "x.rrd"
    r = _python(tmp_path, _CTRL_C_WHILE_COMPILING.format(after=0.4), """
        import sys
        from sort3d_viz.entry import main
        sys.argv = ["sort3d-viz", "run", "synthetic:crossing", "--no-images", "-o", sys.argv[1]]
        main()
        """, args=(str(out),))
    assert r.returncode == 130, r.stderr
    assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr, r.stderr
    assert sorted(p.name for p in tmp_path.glob("*.rrd")) == ["x.interrupted.rrd"]
    events = subprocess.run([sys.executable, "-m", "sort3d_viz", "events", str(tmp_path / "x.interrupted.rrd")],
                            capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert events.returncode == 0, events.stderr
