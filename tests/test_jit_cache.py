"""The compiled-model cache cannot hurt: damaged entries are rebuilt, never loaded; keys know the machine.

Loading a truncated shared library kills the process with a bus error, so the damage is done
between two processes, as it happens to a user (a full disk, an interrupted copy, a shared home
folder): the first process builds, the test damages the file, the second must rebuild and run.
"""
import os
import platform
import subprocess
import sys
import textwrap

import casadi as ca
import pytest

from wmr_casadi.simulation import jit

pytestmark = [pytest.mark.needs_compiler, pytest.mark.compile]

SCRIPT = textwrap.dedent("""
    import json, warnings
    import casadi as ca
    from wmr_casadi.simulation import jit
    x = ca.SX.sym("x", 2)
    f = ca.Function("cache_probe", [x], [ca.sin(x[0]) * x[1]])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        (g,), lib = jit.compiled_library([f], "cacheprobe")
    print(json.dumps({"lib": lib, "value": float(g([1.0, 2.0])), "stats": jit.STATS,
                      "warnings": [str(w.message) for w in caught if w.category is jit.CacheWarning]}))
""")


def run_probe(cache):
    env = dict(os.environ, WMR_JIT_CACHE=str(cache), WMR_JIT="1")
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr  # a bus error would be -7 (SIGBUS) or 135 from a shell
    import json
    return json.loads(proc.stdout.strip().splitlines()[-1])


EXPECTED = float(ca.sin(1.0)) * 2.0


@pytest.mark.subprocess
@pytest.mark.parametrize("damage", ["truncate", "overwrite", "no_checksum"])
def test_damaged_library_is_rebuilt_not_loaded(tmp_path, damage):
    first = run_probe(tmp_path)
    assert first["stats"]["built"] == 1 and first["value"] == pytest.approx(EXPECTED, rel=1e-15)
    lib = first["lib"]
    assert jit.verified(lib)
    data = open(lib, "rb").read()
    if damage == "truncate":
        open(lib, "wb").write(data[:len(data) // 3])
    elif damage == "overwrite":
        open(lib, "wb").write(data[:100] + bytes(len(data) - 100))
    else:
        os.remove(lib + ".sha256")
    assert not jit.verified(lib)
    second = run_probe(tmp_path)
    assert second["lib"] == lib
    assert second["stats"]["rebuilt"] == 1 and second["stats"]["built"] == 1
    assert len(second["warnings"]) == 1 and "damaged" in second["warnings"][0] and lib in second["warnings"][0]
    assert second["value"] == pytest.approx(EXPECTED, rel=1e-15)
    assert jit.verified(lib) and open(lib, "rb").read() == data  # the same bytes again
    third = run_probe(tmp_path)  # and then it is a normal cache hit
    assert third["stats"]["cached"] == 1 and third["stats"]["built"] == 0 and not third["warnings"]


def test_key_holds_the_machine(tmp_path, monkeypatch):
    """A home folder shared by nodes of two architectures keeps one library per architecture."""
    monkeypatch.setenv("WMR_JIT_CACHE", str(tmp_path))
    source = "double cache_probe_arch(double x) { return 2.0 * x; }\n"
    here = jit.build_library(source, "archprobe")
    other = platform.machine() + "_other"
    monkeypatch.setattr(platform, "machine", lambda: other)
    there = jit.build_library(source, "archprobe")
    assert here != there and here.exists() and there.exists()
    assert jit.verified(here) and jit.verified(there)


def test_builds_are_reproducible(tmp_path, monkeypatch):
    """Two processes that build the same model at once write the same bytes (so one checksum fits both)."""
    source = "double cache_probe_repro(double x) { return x + 1.0; }\n"
    libs = []
    for k in range(2):
        monkeypatch.setenv("WMR_JIT_CACHE", str(tmp_path / str(k)))
        libs.append(jit.build_library(source, "reproprobe"))
    assert libs[0].read_bytes() == libs[1].read_bytes()
