"""What each stage of the step reads and writes: the declarations beside the stage functions.

A `Stage` names one stage of a loop ("eval_rod_forces", "plasticity", "kick", …) and the device
fields it reads and writes, spelled group.field as engine/core/device.py groups them ("st.x",
"out.f", "led.diss_damping"; the frame's fields as "bm.theta"). A loop function (the `*_loop`s of
engine/core/kernels/ and engine/core/stages.py) carries, through `@declares`, the function that
lists the stages it runs for a plan and its options: `fn.stages(P, opt)`. The loop's name in
`engine.passes` is those stages' names joined with "+", so the printed names come from the code
that runs. tests/test_stages.py runs every loop alone and checks the declarations bit for bit
(nothing outside `writes` changes; nothing outside `reads` changes a declared write) and checks
the order of every step list (a per-step quantity is read only after this step wrote it).

`reads` is every field whose value before the loop can change what the loop writes; a field
written only in part (the reactions of the fixed components, the loads' buffer at the loaded
particles) is read too: the rest keeps what was there. `carried` ⊆ `reads`: fields read at the
value an earlier step (or the upload) left, on purpose (velocity Verlet's opening kick uses
a_n), which the order check therefore does not ask to be written earlier in the step.
"""
from typing import NamedTuple


class Stage(NamedTuple):
    name: str
    reads: frozenset = frozenset()
    writes: frozenset = frozenset()
    carried: frozenset = frozenset()


def fields(*parts) -> frozenset:
    """The field names in strings of space-separated names (empty strings and None skipped):
    fields("st.x st.v", "st.x_prev" if cond else "")."""
    return frozenset(n for p in parts if p for n in p.split())


def stage(name, reads="", writes="", carried="") -> Stage:
    """A Stage from space-separated field names; `carried` fields are read as well."""
    c = fields(carried)
    return Stage(name, fields(reads) | c, fields(writes), c)


def declares(stages_of, over=""):
    """Decorator for a loop function: `stages_of(P, opt)` lists the stages it runs (a sequence of
    Stage, in the order each element goes through them); `over` names the fields the loop itself
    reads to run (its range: "ctl.n_particles"). Sets `fn.stages(P, opt)`."""
    loop_reads = fields(over)

    def stages(P, opt):
        out = tuple(stages_of(P, opt))
        if out and loop_reads:
            out = (out[0]._replace(reads=out[0].reads | loop_reads),) + out[1:]
        return out

    def attach(fn):
        fn.stages = stages
        return fn
    return attach
