"""The GPU path on a machine without a GPU: Taichi's Vulkan backend runs on Mesa's software
device (lavapipe), so the same kernels are checked there (FACTS.md: it is installed for GGUI).
This found three things that go wrong on Taichi's Vulkan backend and are worked around in the
engine: an f64 field packed at an offset of 4 mod 8 aliases its neighbour (taichi-dev/taichi
#8803: the fields are placed in two trees by width); a serial loop with a compile-time bound runs
only its first iterations (the sweep count is a field); pair slots taken from one shared atomic
counter lost ~6% of the candidate pairs (the parallel broad phase counts, prefix-sums, writes)."""
import json
import math
import os
import subprocess
import sys

import pytest

from render.ggui import vulkan_available
from tests.conftest import ROOT


@pytest.mark.heavy     # a second process compiles every layout for Vulkan on the software device
@pytest.mark.skipif(not vulkan_available(), reason="this Taichi has no Vulkan")
def test_vulkan_backend_matches_the_numpy_reference():
    p = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "backend_check.py"), "vulkan"],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    if out["ran_on"] != "vulkan":
        pytest.skip(f"no Vulkan device here (Taichi ran on {out['ran_on']})")
    assert set(out["layouts"]) == {"gather", "gather+residual", "atomic"}
    for name, err in out["layouts"].items():     # f64 round-off, as on the CPU (test_reference)
        assert err["yielded"], name
        assert err["x"] <= 1e-11 and err["v"] <= 1e-8 and err["eps_p"] <= 1e-11, (name, err)
        assert err["rod_force"] <= 1e-7, (name, err)
    th = 0.524105                                 # the paper's Table 2 on the parallel contacts
    assert out["collision_vi"]["layout"] == "gather"     # auto never takes atomic (float adds)
    v = out["collision_vi"]["v"]
    assert [round(c * 100, 2) for c in (*v[0], *v[1])] == [125.22, -216.63, 374.78, 216.63]
    assert v[1][0] == pytest.approx(5 * math.cos(th) ** 2, abs=1e-9)
    d = out["disc_box"]                           # 1,000 discs through the parallel broad phase
    assert d["layout"] == "gather" and d["steps"] > 100
    assert d["max_overlap_over_r"] < 0.01 and d["inside"]
    assert d["kinetic_over_initial"] == pytest.approx(1.0, rel=1e-2)
