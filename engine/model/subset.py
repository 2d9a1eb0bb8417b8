"""A model with some rods left out (the force method's stage models): the rod columns of the
builder's tables (engine/model/builder.py), taken row by row."""
from __future__ import annotations

from engine.model.builder import model_fields, tables_of

ROD_FIELDS = ("rod_ids", "rod_nodes", "rest_length", "EA", "yield_tension", "yield_compression",
              "euler_load", "damping", "rod_mass", "tension_only", "events")


def rod_subset(model, keep) -> dict:
    """`Model.with_changes` keywords for only the rods `keep` (a boolean mask or indices, in
    order), their events renumbered. The particle masses are left to the caller (the force
    method's stages keep the whole structure's; engine/model/edits.py `delete_rod` builds a
    model whose masses are lumped again)."""
    fields = model_fields(tables_of(model).keep_rods(keep))
    return {k: fields[k] for k in ROD_FIELDS}
