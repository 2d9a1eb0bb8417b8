"""The benchmark's in-turn machinery (tools/bench_turns.py) and the C reference in both its forms
(tools/c_step.c as a program and as a library)."""
import ctypes
import os
import shutil
import subprocess

import pytest

from tools import bench_turns
from tools.bench import compile_c, lattice_model, write_c_input

needs_cc = pytest.mark.skipif(not (shutil.which("gcc") or shutil.which("cc")), reason="no C compiler")


@pytest.fixture(scope="module")
def c_lattice(tmp_path_factory):
    tmp = str(tmp_path_factory.mktemp("c"))
    scene, model, _ = lattice_model(6, 5, tmp, **bench_turns.LATTICE)
    data = os.path.join(tmp, "lat.bin")
    write_c_input(model, data)
    return tmp, model, data


@needs_cc
def test_c_library_steps_as_the_program(c_lattice, monkeypatch):
    """The library's blocks are the program's run: 3 blocks of 4 steps give the program's 12-step
    damping energy (the same loops; Verlet's opening per block does not change the bits, as in
    the engine's advance)."""
    tmp, model, data = c_lattice
    exe, _ = compile_c(tmp)
    lib_path, _ = compile_c(tmp, shared=True)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    for integ in ("verlet", "taylor2", "euler"):
        p = subprocess.run([exe, data, "12", integ, "1e-4"], capture_output=True, text=True, env=env, check=True)
        diss_program = float(p.stdout.split()[1])
        monkeypatch.setenv("OMP_NUM_THREADS", "1")
        # a fresh copy of the library per integrator (its state is global)
        path = os.path.join(tmp, f"lib_{integ}.so")
        shutil.copy(lib_path, path)
        lib = ctypes.CDLL(path)
        lib.c_step_run.restype = ctypes.c_double
        lib.c_step_run.argtypes = [ctypes.c_long, ctypes.c_int, ctypes.c_double]
        assert lib.c_step_load(data.encode()) == 0
        code = lib.c_step_integrator(integ.encode())
        for _ in range(3):
            assert lib.c_step_run(4, code, 1e-4) > 0
        diss_lib = ctypes.c_double.in_dll(lib, "c_step_dissipated").value
        assert diss_program > 0
        assert diss_lib == pytest.approx(diss_program, rel=1e-12), integ


@needs_cc
def test_blocks_are_taken_in_turn_and_summarised(c_lattice):
    """Two C workers on the same lattice, 4 rounds: every round times a block on each side; the
    row's ratio is the median of the per-round ratios, inside its quartiles."""
    tmp, model, data = c_lattice
    lib_path, _ = compile_c(tmp, shared=True)
    env = {"OMP_NUM_THREADS": "1", "FPM_C_DATA": data}
    a, b = bench_turns.Worker("c", lib_path, env), bench_turns.Worker("c", lib_path, env)
    try:
        r = bench_turns.in_turn(a, b, {"integrator": "verlet", "dt": 1e-4}, 4, block_s=0.01)
    finally:
        a.close()
        b.close()
    assert r["rounds"] == 4 and r["steps"] >= 1
    assert r["per_step_a"] > 0 and r["per_step_b"] > 0
    lo, hi = r["ratio_quartiles"]
    assert 0 < lo <= r["ratio"] <= hi


def test_a_worker_error_is_reported_not_hung(tmp_path):
    """A side that cannot build its row answers with an error; the master raises it."""
    w = bench_turns.Worker("engine", str(tmp_path))     # no engine there
    with pytest.raises(RuntimeError, match="bench worker"):
        w.ask(cmd="build", row={"lattice": [4, 4], "integrator": "verlet"})
    w.p.kill()
    w.p.wait()


def test_against_refuses_a_folder_that_is_not_a_checkout(tmp_path, capsys):
    from tools.cli import main
    assert main(["bench", "--against", str(tmp_path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a checkout" in err[0] and str(tmp_path) in err[0]
