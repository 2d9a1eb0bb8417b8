"""`fpm check`: the structure check (docs/files.md) — degree of indeterminacy and mechanisms."""
import sys


def add_parser(sub):
    r = sub.add_parser("check", help="structure check: degree of indeterminacy, mechanisms",
                       epilog="example: fpm check scenes/pratt_bridge.yaml -o check.json --png modes.png")
    r.add_argument("scene")
    r.add_argument("-o", "--output", help="fpm-check/1 JSON file (default: the message on stdout)")
    r.add_argument("--png", help="draw each mechanism mode as arrows on the structure")
    r.set_defaults(func=cmd_check)


def check_output_folder(path, error):
    """An output path whose folder is missing is bad input, found before any work starts."""
    import os
    if path:
        folder = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(folder):
            raise error(f"{path}: the folder {folder} does not exist")


def cmd_check(args):
    from tools.cli_helpers import InputError, load, write_json
    if args.png and not args.png.lower().endswith(".png"):
        raise InputError(f"--png: expected a .png file name, got '{args.png}'")
    for p in (args.output, args.png):
        check_output_folder(p, InputError)
    scene = load(args.scene)
    from engine.analysis.check import check_structure
    from engine.model.model import build_model
    model = build_model(scene)
    c = check_structure(model)
    if args.output:
        write_json(args.output, c.to_json(scene.name))
        print(f"fpm check: {c.message}", file=sys.stderr)
    else:
        print(c.message)
    if args.png:
        from render.mode_figure import mode_figure
        mode_figure(model, c, args.png)
    return 0
