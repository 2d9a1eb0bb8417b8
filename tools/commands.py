"""The subcommands of `fpm`, in the order --help lists them: each module registers its parser and
loads its heavy parts lazily, inside its command."""


def add_parsers(sub):
    from tools import (accuracy, bench, check_cmd, force_method_cmd, influence_cmd, lesson_cmd, render_cmd, run_cmd,
                       scenes_cmd, view_cmd)
    from tools import exercise_cmd
    run_cmd.add_parser(sub)
    render_cmd.add_parser(sub)
    force_method_cmd.add_parser(sub)
    accuracy.add_parser(sub)
    bench.add_parser(sub)
    view_cmd.add_parser(sub)
    lesson_cmd.add_parser(sub)
    check_cmd.add_parser(sub)
    influence_cmd.add_parser(sub)
    scenes_cmd.add_parser(sub)
    exercise_cmd.add_parser(sub)
