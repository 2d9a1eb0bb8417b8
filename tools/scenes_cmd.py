"""`fpm scenes`: the shipped scenes, by the short name every command accepts."""
from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("scenes", help="list the shipped scenes (each command takes their short names)",
                       epilog="example: fpm scenes; then fpm render hyperstatic_square -o square.gif")
    p.add_argument("--paths", action="store_true", help="print each scene's file path too")
    p.set_defaults(func=cmd_scenes)


def cmd_scenes(args) -> int:
    from engine.model.scene import SceneError, load_scene
    from tools.shipped import shipped_scenes
    for name, path in shipped_scenes():
        try:
            title = load_scene(path).name
        except SceneError:
            title = "(does not load)"
        print(f"{name:32s} {title}" + (f"   {path}" if args.paths else ""))
    return 0
