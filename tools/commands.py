"""Subcommands beyond `run`: each registers its parser and imports its module only when used."""


def add_parsers(sub):
    pass
