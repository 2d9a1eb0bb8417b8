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


@needs_cc
@pytest.mark.parametrize("integ", ["verlet", "taylor2", "euler"])
def test_the_c_step_is_the_engines_step(tmp_path, integ):
    """The C reference does the engine's work, not less: after 200 steps of a loaded, damped
    lattice that yields, its displacements, plastic flow included, and its damping energy are
    the engine's to round-off (its strain is len/L0 − 1 where the engine takes (len − L0)/L0, and
    it sums a particle's forces in its own order: a few ulp per step)."""
    import numpy as np
    from engine.run.runner import make_simulation, settings_for
    from engine.run.stability import auto_dt
    from engine.model.effects import infer_effects
    tmp = str(tmp_path)
    scene, model, _ = lattice_model(6, 5, tmp, load=1.0, fy=60.0, damping=50.0)
    data = os.path.join(tmp, "lat.bin")
    write_c_input(model, data)
    dt, steps = auto_dt(model, infer_effects(model), 1.0), 200
    lib_path, _ = compile_c(tmp, shared=True)
    lib = ctypes.CDLL(lib_path)
    lib.c_step_run.restype = ctypes.c_double
    lib.c_step_run.argtypes = [ctypes.c_long, ctypes.c_int, ctypes.c_double]
    lib.c_step_x.restype = ctypes.c_double
    lib.c_step_x.argtypes = [ctypes.c_long]
    assert lib.c_step_load(data.encode()) == 0
    lib.c_step_run(steps, lib.c_step_integrator(integ.encode()), dt)
    xc = np.array([lib.c_step_x(k) for k in range(2 * model.n_particles)]).reshape(-1, 2)
    st = settings_for(scene, model, dt=dt, integrator=integ)
    sim = make_simulation(model, st)
    sim.advance(steps)
    state = sim.get_state()
    assert (state.eps_p != 0).any()                           # it yields: the return map is compared
    u_engine, u_c = state.x - model.x0, xc - model.x0
    scale = np.abs(u_engine).max()
    assert scale > 0 and np.abs(u_c - u_engine).max() <= 1e-9 * scale
    diss_c = ctypes.c_double.in_dll(lib, "c_step_dissipated").value
    diss_engine = sim.measure()["dissipated_damping"]
    assert diss_engine > 0 and diss_c == pytest.approx(diss_engine, rel=1e-9)


@needs_cc
def test_the_bandwidth_probe_measures_copy_and_triad(tmp_path):
    """tools/bandwidth.c on small arrays: both rates positive and of one order (a triad moves
    1.5 × a copy's bytes per element in about 1.5 × its time on any memory: 0.3–3 × each other)."""
    from tools.bench_memory import bandwidth
    bw = bandwidth(str(tmp_path), threads=1, n=1 << 20, reps=3)
    assert bw["threads"] == 1 and bw["doubles"] == 1 << 20
    assert bw["copy_GBps"] > 0.1 and 0.3 < bw["triad_GBps"] / bw["copy_GBps"] < 3
