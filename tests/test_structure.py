"""The layering (STYLE.md): engine/ never imports render/ or tools/; tools/ and render/ have no
import cycle (tools: cli → commands → *_cmd → cli_helpers, never back to cli). Every import
counts, also those inside functions (that is where the cycles hid)."""
import ast
import functools
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("engine", "render", "tools")


def modules():
    """{'tools.cli': path, ...} for every module of the packages."""
    out = {}
    for pkg in PACKAGES:
        for folder, _, files in os.walk(os.path.join(ROOT, pkg)):
            for f in files:
                if f.endswith(".py"):
                    rel = os.path.relpath(os.path.join(folder, f), ROOT)[:-3].replace(os.sep, ".")
                    out[rel.removesuffix(".__init__")] = os.path.join(folder, f)
    return out


@functools.lru_cache(maxsize=1)
def import_graph():
    """module → the set of project modules it imports (`from tools import cli` names tools.cli)."""
    mods = modules()
    graph = {}
    for name, path in mods.items():
        package = name if path.endswith("__init__.py") else name.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(open(path, encoding="utf-8").read(), path)):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            deps |= {t for t in targets if t in mods and t != name}
        graph[name] = deps
    return graph


def cycles(graph, within):
    """The import cycles among the modules of one package (each as a list of names)."""
    nodes = {n for n in graph if n == within or n.startswith(within + ".")}
    found, state = [], {}

    def visit(n, path):
        state[n] = "open"
        for d in sorted(graph[n] & nodes):
            if state.get(d) == "open":
                found.append(path[path.index(d):] + [d])
            elif d not in state:
                visit(d, path + [d])
        state[n] = "done"
    for n in sorted(nodes):
        if n not in state:
            visit(n, [n])
    return found


def test_the_graph_sees_local_and_relative_imports():
    g = import_graph()
    assert "tools.commands" in g["tools.cli"]           # a module-level `from tools import commands`
    assert "tools.run_cmd" in g["tools.commands"]       # an import inside a function
    assert "engine.statics" in g["engine.force_method"]  # a relative `from . import statics`
    assert cycles({"p.a": {"p.b"}, "p.b": {"p.a"}}, "p") == [["p.a", "p.b", "p.a"]]


def test_engine_never_imports_render_or_tools():
    g = import_graph()
    bad = {(m, d) for m, deps in g.items() if m.startswith("engine") for d in deps
           if d.startswith(("render", "tools"))}
    assert not bad


def test_no_import_cycles_in_tools_and_render():
    # engine/ still has two, both through lazy imports: statics ↔ stiffness_sparse (Mechanism)
    # and scene ↔ limits (_Ctx), both lazy; they are not broken up yet
    g = import_graph()
    for pkg in ("tools", "render"):
        assert cycles(g, pkg) == [], pkg


def test_commands_import_the_cli_helpers_never_the_cli():
    g = import_graph()
    assert not {m for m, deps in g.items() if "tools.cli" in deps}
