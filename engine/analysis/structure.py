"""What a structure check says: its numbers, its mechanisms, and which particles are joints
(shared by the truss check, engine/analysis/check.py, and the frame check, frame_check.py)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FORMAT = "fpm-check/1"
TOL = 1e-9          # zero eigenvalue of Bᵀ B, relative to its largest (Gershgorin bound)
DENSE_DOF = 600     # up to this many free components: dense eigendecomposition
MAX_MODES = 12      # mechanisms listed (and searched for on the sparse path)
WARN_MAX = 5        # warnings() lines before one summary line


@dataclass
class Mechanism:
    kind: str            # "rigid-body" | "internal"
    description: str     # "free to translate along y", "node E can move without stretching a rod", ...
    mode: dict           # particle id -> [ux, uy] normalised to a largest component of 1


@dataclass
class StructureCheck:
    dimension: int
    joints: int
    rods: int
    restraints: int
    indeterminacy: int
    stable: bool
    mechanisms: list
    message: str
    count: int = 0             # independent mechanisms (`mechanisms` lists at most max_modes)
    free_bodies: int = 0       # particles left out of the structure (no rod, no support)
    vectors: list = field(default_factory=list, repr=False)   # the modes as (N, d) arrays
    cables: list | None = None   # ids of the cables that must be taut for this stability
                                 # (None: the model has no cables; docs/dynamics.md)
    slack_mechanisms: int | None = None   # independent mechanisms with every cable slack

    def warnings(self) -> list:
        """One line per mechanism (at most WARN_MAX, then one line for the rest)."""
        out = [f"structure check: {m.description} ({m.kind} mechanism)" for m in self.mechanisms[:WARN_MAX]]
        rest = max(self.count, len(self.mechanisms)) - len(out)
        if rest > 0:
            out.append(f"structure check: {rest} more independent mechanisms (fpm check SCENE lists them)")
        return out

    def to_json(self, scene_name) -> dict:
        return {"format": FORMAT, "scene": scene_name, "dimension": self.dimension,
                "joints": self.joints, "rods": self.rods, "restraints": self.restraints,
                "indeterminacy": self.indeterminacy, "stable": self.stable,
                "mechanisms": [{"kind": m.kind, "description": m.description, "mode": m.mode}
                               for m in self.mechanisms],
                "message": self.message,
                **({} if self.cables is None else {"cables_must_be_taut": list(self.cables),
                                                   "mechanisms_with_cables_slack": self.slack_mechanisms})}


def structure_joints(model):
    """(N,) bool: particles that are part of the structure (attached to a rod, or supported)."""
    mask = model.support.any(axis=1).copy()
    if model.n_rods:
        mask[model.rod_nodes.ravel()] = True
    return mask
