"""The shipped scenes: where they are, and a scene named by its short name.

In a checkout they are the folder scenes/; an installed package carries the same files as the
package `fpm_scenes` (pyproject.toml maps it to scenes/). So `fpm run two_bar` (or
`fpm run scenes/two_bar.yaml` from anywhere) finds the shipped scene when no such file exists
where the user is; a file that does exist always wins. `fpm scenes` lists them."""
from __future__ import annotations

import importlib.util
import os

CHECKOUT_SCENES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scenes")


def scene_dir() -> str:
    """The folder of the shipped scenes: the installed `fpm_scenes`, else the checkout's scenes/."""
    spec = importlib.util.find_spec("fpm_scenes")
    for place in (spec.submodule_search_locations or []) if spec else []:
        if os.path.isdir(place):
            return place
    return CHECKOUT_SCENES


def shipped_path(name) -> str:
    """The shipped scene's path for `name` (e.g. "scenes/two_bar.yaml" or "two_bar"), or ""."""
    rel = name.replace("\\", "/")
    if rel.startswith("scenes/"):
        rel = rel[len("scenes/"):]
    if os.path.isabs(rel) or ".." in rel.split("/"):
        return ""
    base = scene_dir()
    for cand in (rel, rel + ".yaml"):
        path = os.path.join(base, cand)
        if os.path.isfile(path):
            return path
    return ""


def resolve_scene(path) -> str:
    """`path` itself when it exists (or cannot be a shipped scene), else the shipped scene."""
    if not isinstance(path, str) or not path or os.path.exists(path):
        return path
    return shipped_path(path) or path


def shipped_scenes() -> list:
    """(short name, path) of every shipped scene, sorted."""
    base = scene_dir()
    out = []
    for root, _, files in os.walk(base):
        for f in files:
            if f.endswith(".yaml"):
                full = os.path.join(root, f)
                out.append((os.path.relpath(full, base)[:-5].replace(os.sep, "/"), full))
    return sorted(out)
