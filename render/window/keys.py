"""The window's keys as data: one table per mode (2D, 2D build, 3D, 3D build), each row the key
names GGUI reports (`ti.ui.UP` is "Up", `ti.ui.SPACE` is " "), the action (the window's method
`do_<action>`) and its help line. The event loop (render/window/loop.py) looks a pressed key up
here; the panel's key help is made from the same rows, so it lists exactly the keys that work.

A key means one thing wherever it is bound: the 2D and 3D tables share every row of the keys both
windows have (Esc, Up, Down, + / -, h, ...); 3D adds the camera turns, build mode adds `c`, and
2D build mode `t`, the choice of the next member drawn (a rod or a beam: frames are planar)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Binding:
    keys: tuple          # GGUI key names that run the action
    action: str          # the window's method do_<action>
    help: str            # one line of the on-screen help


def _rows(*rows):
    return tuple(Binding(tuple(keys), action, text) for keys, action, text in rows)


SHARED = _rows(
    ((" ",), "run_pause", "run / pause"),
    (("s",), "step", "step: advance 100 substeps"),
    (("r",), "reset", "reset to the scene's start"),
    (("Up",), "load_up", "load factor x 1.1"),
    (("Down",), "load_down", "load factor / 1.1"),
    (("+", "=", "equal", "plus"), "zoom_in", "zoom in"),
    (("-", "minus"), "zoom_out", "zoom out"),
    (("h",), "fit_view", "fit the view to the structure"),
    (("l",), "labels", "rod force labels on / off"),
    (("i",), "node_ids", "node ids on / off"),
    (("b",), "build_mode", "build mode on / off"),
    (("f",), "pin", "pin / unpin the selected particle (a frame's joint: pin, clamp, free)"),
    (("x", "Delete", "BackSpace"), "delete", "delete the selection"),
    (("z",), "undo", "undo the last edit"),
    (("y",), "redo", "redo"),
    (("p",), "screenshot", "save a PNG of the window's drawing"),
    (("w",), "save", "save edited_scene.yaml"),
    (("Escape",), "escape", "end the rod chain being drawn, else quit"),
)
BUILD = _rows(
    (("c",), "end_chain", "end the rod chain (or right click)"),
)
BUILD2D = _rows(
    (("t",), "next_member", "next member drawn: rod / beam"),
)
CAMERA3D = _rows(
    (("Left",), "turn_left", "turn the view 10 deg left (azimuth)"),
    (("Right",), "turn_right", "turn the view 10 deg right (azimuth)"),
    (("Prior", "Page_Up", "q"), "tilt_up", "raise the view 10 deg (elevation)"),
    (("Next", "Page_Down", "e"), "tilt_down", "lower the view 10 deg (elevation)"),
)

TABLES = {
    "2d": SHARED,
    "2d build": SHARED + BUILD + BUILD2D,
    "3d": SHARED + CAMERA3D,
    "3d build": SHARED + BUILD + CAMERA3D,
}

# how a key name reads in the help (GGUI's names for the rest)
SHOWN = {" ": "space", "equal": "=", "plus": "+", "minus": "-", "Prior": "PageUp", "Page_Up": "PageUp",
         "Next": "PageDown", "Page_Down": "PageDown", "BackSpace": "Backspace", "Escape": "Esc"}


def mode(dim, build):
    """The table's name for a window of `dim` (2 or 3), in build mode or not."""
    return f"{dim}d" + (" build" if build else "")


def lookup(table, key):
    """The binding of `key` in `table`, or None (the loop logs it as ignored)."""
    for b in table:
        if key in b.keys:
            return b
    return None


def key_label(binding):
    """'+ / =' for ('+', '=', 'equal', 'plus'): each key as the help shows it, once."""
    shown = []
    for k in binding.keys:
        s = SHOWN.get(k, k)
        if s not in shown:
            shown.append(s)
    return " / ".join(shown)


def help_lines(table):
    """The on-screen help: one 'keys: what they do' line per row of the table."""
    return [f"{key_label(b)}: {b.help}" for b in table]
