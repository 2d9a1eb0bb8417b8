"""The interactive GGUI window of `fpm view` (docs/user-guide.md, "The interactive window").

app2d.py, app3d.py  the 2D and 3D windows (`ViewerApp`, `ViewerApp3D`): what a click, a drag and
                    each key's action do on the live `engine.session.commands.Session`
loop.py             the one event loop both run: GGUI events → the mode's key table → the action,
                    a refused edit shown in the panel, the run monitor's step and verdict per frame
keys.py             the key tables (one per mode, as data) and the on-screen help made from them
state.py            the run monitor: real-time pacing, the verdict, the structure check, accuracy
panel.py            the imgui control panel;  predict.py its predict mode
draw2d.py, draw3d.py, canvas.py  the live drawing (2D canvas, 3D scene) and the GGUI primitives
"""
from render.window.app2d import ViewerApp
from render.window.app3d import ViewerApp3D

__all__ = ["ViewerApp", "ViewerApp3D"]
