"""Subcommands beyond `run`: each registers its parser; modules load their heavy parts lazily."""


def add_parsers(sub):
    from tools import render_cmd
    render_cmd.add_parser(sub)
