"""Seeded random plane trusses for the differential tests (tests/test_statics_random.py).

`random_truss(rng)` returns a scene document (the dict a YAML scene file parses to): a Warren,
Pratt, Howe or X-braced girder, a cantilever or a cloud of nodes joined to their neighbours;
statically determinate or not; pins and rollers; EA from 1e5 to 1e9 N; loads (some on supports)
scaled so that the largest rod strain of the linear solution is 3e-6–3e-5 (small-displacement
statics, which the direct-stiffness solver is); gravity on some, with a self-weight comparable to
the loads; yield limits on some, 3–5× the rod's linear force and at least 0.5× the largest
(never reached, even by the overshoot of a suddenly applied load). The document
goes through `parse_scene` like any scene file.
"""
from __future__ import annotations

import numpy as np

from engine.analysis import statics
from engine.model.model import build_model
from engine.model.scene import parse_scene

KINDS = ("warren", "pratt", "howe", "xbraced", "cantilever", "cloud")
COND_MAX = 1e5    # condition number of K_ff: near-mechanisms are left to tests of their own


def _condition(model):
    K = statics.stiffness(model)
    free = ~model.support.reshape(-1)
    w = np.linalg.eigvalsh(K[np.ix_(free, free)])
    return w.max() / w.min()


def _girder(kind, n, w, h):
    """Nodes and rods of a simply supported girder of n panels (bottom chord on y = 0)."""
    pos, rods = [], []
    bot = [len(pos) + i for i in range(n + 1)]
    pos += [(i * w, 0.0) for i in range(n + 1)]
    rods += [(bot[i], bot[i + 1]) for i in range(n)]
    if kind == "warren":
        top = [len(pos) + i for i in range(n)]
        pos += [((i + 0.5) * w, h) for i in range(n)]
        rods += [(top[i], top[i + 1]) for i in range(n - 1)]
        for i in range(n):
            rods += [(bot[i], top[i]), (top[i], bot[i + 1])]
        return pos, rods, bot[0], bot[-1]
    top = {i: len(pos) + k for k, i in enumerate(range(1, n))}
    pos += [(i * w, h) for i in range(1, n)]
    rods += [(top[i], top[i + 1]) for i in range(1, n - 1)]
    rods += [(bot[0], top[1]), (top[n - 1], bot[n])]          # end posts (inclined)
    rods += [(bot[i], top[i]) for i in range(1, n)]           # verticals
    for i in range(1, n - 1):                                 # panel i .. i + 1
        down = (top[i], bot[i + 1]) if i + 1 <= n / 2 else (bot[i], top[i + 1])
        up = (bot[i], top[i + 1]) if i + 1 <= n / 2 else (top[i], bot[i + 1])
        if kind in ("pratt", "xbraced"):
            rods.append(down)
        if kind in ("howe", "xbraced"):
            rods.append(up)
    return pos, rods, bot[0], bot[-1]


def _cantilever(n, w, h):
    pos = [(i * w, 0.0) for i in range(n + 1)] + [(i * w, h) for i in range(n + 1)]
    b, t = (lambda i: i), (lambda i: n + 1 + i)
    rods = [(b(i), b(i + 1)) for i in range(n)] + [(t(i), t(i + 1)) for i in range(n)]
    rods += [(b(i), t(i)) for i in range(1, n + 1)]
    rods += [(t(i), b(i + 1)) if i % 2 == 0 else (b(i), t(i + 1)) for i in range(n)]
    return pos, rods, b(0), t(0)


def _cloud(rng, n):
    """n nodes in a box, each joined to its 3–4 nearest neighbours (no duplicates)."""
    pos = rng.uniform((0, 0), (rng.uniform(3, 12), rng.uniform(1, 4)), size=(n, 2))
    rods = set()
    for i in range(n):
        d = np.hypot(*(pos - pos[i]).T)
        for j in np.argsort(d)[1:1 + int(rng.integers(3, 5))]:
            rods.add((min(i, j), max(i, j)))
    left, right = int(np.argmin(pos[:, 0])), int(np.argmax(pos[:, 0]))
    return [tuple(p) for p in pos], sorted(rods), left, right


def _geometry(rng, kind):
    if kind == "cloud":
        return _cloud(rng, int(rng.integers(6, 13)))
    w, h = rng.uniform(0.5, 3.0), rng.uniform(0.5, 3.0)
    if kind == "cantilever":
        return _cantilever(int(rng.integers(2, 6)), w, h)
    return _girder(kind, int(rng.integers(2, 8)), w, h)


def _doc(pos, rods, support, EA, mu, C, loads, gravity, yields, tolerance, mode):
    parts = []
    for i, p in enumerate(pos):
        d = {"id": f"n{i}", "pos": [float(p[0]), float(p[1])]}
        if support.get(i):
            d["support"] = support[i]
        parts.append(d)
    rod_list = []
    for r, (i, j) in enumerate(rods):
        d = {"id": f"r{r}", "nodes": [f"n{i}", f"n{j}"], "EA": float(EA[r]),
             "mass_per_length": float(mu[r]), "damping": float(C[r])}
        if yields is not None:
            d["yield_tension"], d["yield_compression"] = float(yields[r][0]), float(yields[r][1])
        rod_list.append(d)
    doc = {"format": "fpm-scene/1", "name": "random truss",
           "simulation": {"dt": "auto", "duration": 1.0e4, "stop": "equilibrium",
                          "tolerance": float(tolerance), "mode": mode},
           "particles": parts, "rods": rod_list,
           "loads": [{"node": f"n{i}", "force": [float(f[0]), float(f[1])]} for i, f in loads]}
    if gravity:
        doc["gravity"] = [0.0, -9.81]
    return doc


def random_truss(rng, kind=None, gravity=None, yields=None, mode="static", tolerance=None, effects=None):
    """A seeded random truss scene document and a description of its draw (for messages)."""
    for _ in range(50):
        k = kind or KINDS[int(rng.integers(len(KINDS)))]
        pos, rods, a, b = _geometry(rng, k)
        if len(rods) > 33:
            continue
        support = {a: ["x", "y"], b: ["x", "y"] if rng.random() < 0.3 else ["y"]}
        if k == "cantilever":
            support = {a: ["x", "y"], b: ["x", "y"]}
        n, R = len(pos), len(rods)
        EA0 = 10 ** rng.uniform(5, 9)
        EA = EA0 * rng.uniform(0.5, 2.0, R)
        L = np.array([np.hypot(*np.subtract(pos[j], pos[i])) for i, j in rods])
        grav = bool(rng.random() < 0.5) if gravity is None else gravity
        free = [i for i in range(n) if i not in support]
        # 1-3 loaded nodes, one of them a support now and then
        nodes = list(rng.choice(free, size=min(len(free), int(rng.integers(1, 4))), replace=False))
        if rng.random() < 0.4:
            nodes.append(a if rng.random() < 0.5 else b)
        loads = [(int(i), rng.normal(size=2)) for i in nodes]
        # linear solutions for the unit loads and for a unit self-weight, then scale both
        base = _doc(pos, rods, support, EA, np.ones(R), np.zeros(R), loads, grav, None, 1e-6, mode)
        model = build_model(parse_scene(base))
        try:
            eps_load = np.abs(statics.solve(model, F=model.external_force(0, with_gravity=False))["N"] / EA)
            eps_g = (np.abs(statics.solve(model, F=model.external_force(0) - model.external_force(0, False))["N"]
                            / EA) if grav else None)
        except statics.Mechanism:
            continue
        if eps_load.max() == 0 or not np.isfinite(eps_load).all() or _condition(model) > COND_MAX:
            continue
        target = 10 ** rng.uniform(np.log10(3e-6), np.log10(3e-5))
        s = target / eps_load.max()
        loads = [(i, f * s) for i, f in loads]
        if grav:
            mu = rng.uniform(0.3, 1.0) * target / eps_g.max() * rng.uniform(0.7, 1.3, R)
        else:
            mu = 4e-8 * EA * rng.uniform(0.5, 2.0, R)
        # rod damping near critical for the rod on its own lumped mass (dynamic runs)
        C = rng.uniform(0.3, 1.0) * 2.0 * np.sqrt(EA / L * mu * L / 2)
        doc = _doc(pos, rods, support, EA, mu, C, loads, grav, None, 1e-6, mode)
        N = statics.solve(build_model(parse_scene(doc)))["N"]
        ylim = None
        if (rng.random() < 0.4) if yields is None else yields:
            # 3-5x the final force (a suddenly applied load overshoots by up to 2x in a
            # dynamic run), and never below 0.5 of the largest (a rod with no final force
            # still carries some while the structure moves: 2.7x of 0.3 was reached)
            lim = rng.uniform(3.0, 5.0, R) * np.maximum(np.abs(N), 0.5 * np.abs(N).max())
            ylim = list(zip(lim, lim))
        tol = tolerance if tolerance is not None else float(rng.choice([1e-6, 1e-8, 1e-10]))
        doc = _doc(pos, rods, support, EA, mu, C, loads, grav, ylim, tol, mode)
        if effects is not None:
            doc["effects"] = list(effects)
        what = (f"{k}: {n} nodes, {R} rods, EA~{EA0:.2g} N, gravity {grav}, yield {ylim is not None}, "
                f"tol {tol:g}, loads on {[f'n{i}' for i, _ in loads]}, supports "
                f"{ {f'n{i}': s for i, s in support.items()} }")
        return doc, what
    raise RuntimeError("no stable random truss drawn in 50 tries")
