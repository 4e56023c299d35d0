"""``gridcov compile`` leaves the kernels' cache that the commands look for: after it, a
fresh process running them compiles nothing."""

import os
import subprocess
import sys
import textwrap

from conftest import ROOT

COUNT_COMPILES = textwrap.dedent("""
    import sys
    from numba.core import event

    compiled = []

    class Count(event.Listener):
        def on_start(self, ev):
            compiled.append(ev.data["dispatcher"].py_func.__qualname__)

        def on_end(self, ev):
            pass

    event.register("numba:compile", Count())
    from gridcov.cli import main
    for argv in COMMANDS:
        status = main(argv)
        assert status == 0, (argv, status)
    print("compiled:", ",".join(sorted(set(compiled))))
""")


def test_compile_leaves_the_cache_the_commands_use(tmp_path):
    (tmp_path / "sites.json").write_text("[[1.0, 1.0], [3.0, 2.0], [2.0, 3.5]]")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-m", "gridcov", "compile"], env=env, capture_output=True, text=True,
                          timeout=900, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "compiled gridcov's kernels" in done.stdout
    assert any(name.endswith(".nbc") for _, _, files in os.walk(tmp_path / "cache") for name in files)
    commands = [["run", "maps/u_passage.yaml", "--robots", "12", "--iterations", "6", "--quiet", "--no-animation",
                 "--out", str(tmp_path / "run")],
                ["run", "maps/office.yaml", "--robots", "6", "--iterations", "4", "--method", "fmm",
                 "--centroid", "geodesic", "--quiet", "--no-animation", "--out", str(tmp_path / "fmm")],
                ["partition", "maps/office.yaml", "--sites", str(tmp_path / "sites.json"), "--snap",
                 "--out", str(tmp_path / "part")]]
    script = f"COMMANDS = {commands!r}\n" + COUNT_COMPILES
    probe = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=900,
                           cwd=ROOT)
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.strip().splitlines()[-1] == "compiled:", probe.stdout
