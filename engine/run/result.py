"""The result file, `fpm-result/1` (docs/files.md)."""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from contextlib import contextmanager

import numpy as np

from engine.model.model import buckled, yielded

FORMAT = "fpm-result/1"
def rod_geometry(model, x):
    d = x[model.rod_nodes[:, 1]] - x[model.rod_nodes[:, 0]]
    length = np.sqrt((d ** 2).sum(axis=1))
    return length, (length - model.rest_length) / model.rest_length


def _f(v):
    v = float(v)
    return v if math.isfinite(v) else None


def build_result(model, settings, outcome, scene_name, brief=False) -> dict:
    st, x, v = outcome.state, outcome.state.x, outcome.state.v
    e = outcome.energy
    res = {
        "format": FORMAT, "scene": scene_name, "status": outcome.status, "message": outcome.message,
        "time": outcome.time, "steps": outcome.steps,
        "dt": outcome.dt if getattr(outcome, "dt", None) is not None else settings.dt,
        "integrator": settings.integrator, "precision": settings.precision,
        # always a list, empty when nothing: the checks before the run, then what it found
        "warnings": list(settings.warnings) + list(getattr(outcome, "warnings", None) or ()),
        "effects": sorted(settings.effects), "wall_seconds": round(outcome.wall_seconds, 4),
    }
    if outcome.engine:
        res["engine"] = outcome.engine    # beyond the result contract (docs/files.md): how it ran (layout, passes, launches)
    if not brief:
        react = outcome.derived["reaction"]
        react = np.where(model.support, react, 0.0)
        axes = range(x.shape[1])                  # x, y (and z in 3D)
        res["particles"] = {
            pid: {"pos": [_f(x[i, c]) for c in axes], "vel": [_f(v[i, c]) for c in axes],
                  "displacement": [_f(x[i, c] - model.x0[i, c]) for c in axes],
                  "reaction": [_f(react[i, c]) + 0.0 for c in axes]}
            for i, pid in enumerate(model.particle_ids)}
        length, strain = rod_geometry(model, x)
        force = outcome.derived["rod_force"]
        yl, bk = yielded(model, force), buckled(model, force)
        res["rods"] = {
            rid: {"force": _f(force[j]), "strain": _f(strain[j]), "plastic_strain": _f(st.eps_p[j]),
                  "yielded": bool(yl[j]), "buckled": bool(bk[j]), "length": _f(length[j])}
            for j, rid in enumerate(model.rod_ids)}
        if model.events:                      # a member loss: which rods are gone (force 0)
            removed = outcome.derived.get("removed", np.zeros(model.n_rods, bool))
            for j, rid in enumerate(model.rod_ids):
                res["rods"][rid]["removed"] = bool(removed[j])
        if getattr(model, "beams", None) is not None:
            from engine.model.beams import add_results
            add_results(res, model, st, outcome.derived)
    else:
        res["particles"], res["rods"] = {}, {}
        res["summary"] = {"particles": model.n_particles, "rods": model.n_rods,
                          "max_displacement": e["max_displacement"]}
    res["energy"] = {"kinetic": e["kinetic"], "strain": e["strain"],
                     "work_external": e["work_loads"] - e["gravity_potential"],
                     "dissipated_damping": e["dissipated_damping"],
                     "dissipated_plastic": e["dissipated_plastic"],
                     "dissipated_contacts": e.get("dissipated_contacts", 0.0)}
    if model.events:      # the strain energy the removed rods held, gone with them (docs/dynamics.md)
        res["energy"]["dissipated_removal"] = e.get("dissipated_removal", 0.0)
    return res


def balance_error(e, base=None) -> float:
    """The energy ledger's imbalance relative to its largest term (docs/numerics.md): kinetic +
    strain + dissipated (damping, plastic, contacts, removed rods) − (initial energy + work_external), over the
    largest of those. `e`: Simulation.measure() (or an Outcome's energy, which also holds the
    run's "initial" kinetic + strain energy); `base`: the measure at the start of the count
    (default: the run's start, e["initial"])."""
    terms = ledger_terms(e)
    if base is not None:
        b = ledger_terms(base)
        initial = b["kinetic"] + b["strain"]
        for k in ("work", "damping", "plastic", "contacts", "removal"):
            terms[k] -= b[k]
    else:
        initial = e.get("initial", 0.0)
    lost = terms["damping"] + terms["plastic"] + terms["contacts"] + terms["removal"]
    lhs = terms["kinetic"] + terms["strain"] + lost
    scale = max(abs(terms["kinetic"]), abs(terms["strain"]), abs(terms["damping"]), abs(terms["plastic"]),
                abs(terms["contacts"]), abs(terms["removal"]), abs(initial), abs(terms["work"]), 1e-300)
    return (lhs - initial - terms["work"]) / scale


def ledger_terms(e) -> dict:
    """The ledger's terms [J] from Simulation.measure()'s dict."""
    return {"kinetic": e["kinetic"], "strain": e["strain"],
            "work": e["work_loads"] - e["gravity_potential"], "damping": e["dissipated_damping"],
            "plastic": e["dissipated_plastic"], "contacts": e.get("dissipated_contacts", 0.0),
            "removal": e.get("dissipated_removal", 0.0)}


class WriteError(OSError):
    """An output file that could not be written; str() names the user's path."""


_TEMPS = set()      # temporary files and folders of this process, removed on any exit path


def temp_paths():
    return set(_TEMPS)


def remove_temps():
    """Remove every temporary file/folder this process still holds (a signal handler's cleanup)."""
    for tmp in list(_TEMPS):
        try:
            if os.path.isdir(tmp):
                shutil.rmtree(tmp, ignore_errors=True)
            elif os.path.exists(tmp):
                os.unlink(tmp)
        except OSError:
            pass
        _TEMPS.discard(tmp)


def _remove_orphans(folder):
    """Temporary files left by an fpm process that was killed (SIGKILL gives no chance to clean
    up): `.fpm-<pid>-…` whose process no longer exists."""
    try:
        names = [n for n in os.listdir(folder) if n.startswith(".fpm-")]
    except OSError:
        return
    for n in names:
        pid = n.split("-")[1]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
            continue                    # still running: not ours to touch
        except ProcessLookupError:
            pass
        except OSError:
            continue
        full = os.path.join(folder, n)
        shutil.rmtree(full, ignore_errors=True) if os.path.isdir(full) else _unlink(full)


def _unlink(path):
    try:
        os.unlink(path)
    except OSError:
        pass


def new_temp(path, folder=False):
    """A temporary sibling of `path` (file or folder), registered for cleanup."""
    parent = os.path.dirname(os.path.abspath(path))
    _remove_orphans(parent)
    prefix = f".fpm-{os.getpid()}-{os.path.basename(path)[:40]}-"
    try:
        if folder:
            tmp = tempfile.mkdtemp(dir=parent, prefix=prefix)
        else:
            fd, tmp = tempfile.mkstemp(dir=parent, prefix=prefix, suffix=".tmp")
            os.close(fd)
    except OSError as e:
        raise WriteError(f"cannot write '{path}': {e.strerror}") from None
    _TEMPS.add(tmp)
    return tmp


def forget_temp(tmp):
    _TEMPS.discard(tmp)


def fsync_path(path):
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path):
    """Yield a temporary file name beside `path`; on success it is fsynced and renamed onto
    `path` (never a half-written file); on any error or interrupt it is removed."""
    tmp = new_temp(path)
    try:
        yield tmp
        fsync_path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)      # mkstemp makes 0600; a result file is an ordinary file
        try:
            os.replace(tmp, path)
        except OSError as e:
            raise WriteError(f"cannot write '{path}': {e.strerror}") from None
        fsync_path(os.path.dirname(os.path.abspath(path)))
    finally:
        if os.path.exists(tmp):
            _unlink(tmp)
        _TEMPS.discard(tmp)


def write_atomic(path, text):
    """Write via a temporary file in the same folder, fsync, rename: never a half-written file."""
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            fh.write(text)


def dumps(res) -> str:
    return json.dumps(res, indent=1, allow_nan=False)
