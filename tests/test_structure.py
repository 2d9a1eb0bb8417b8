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
    assert "engine.analysis.statics" in g["engine.lessons.force_method"]  # a relative `from . import statics`
    assert cycles({"p.a": {"p.b"}, "p.b": {"p.a"}}, "p") == [["p.a", "p.b", "p.a"]]


def test_engine_never_imports_render_or_tools():
    g = import_graph()
    bad = {(m, d) for m, deps in g.items() if m.startswith("engine") for d in deps
           if d.startswith(("render", "tools"))}
    assert not bad


def test_no_import_cycles():
    g = import_graph()
    for pkg in ("engine", "tools", "render"):
        assert cycles(g, pkg) == [], pkg


# engine/'s layers, lowest first (docs/architecture.md). A module imports its own layer and the
# layers below; layers of one rank (core and analysis: the step and the linear answer; lessons
# and session) never import each other.
LAYERS = {"model": 0, "core": 1, "analysis": 1, "run": 2, "lessons": 3, "session": 3}


def layer(module):
    """engine.run.runner -> 'run'; the engine package itself -> None."""
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in LAYERS) else None


def test_engine_is_in_layers_and_each_imports_only_below():
    g = import_graph()
    mods = [m for m in g if m.startswith("engine.")]
    assert {layer(m) for m in mods} == set(LAYERS)        # every module sits in a layer
    bad = []
    for m in mods:
        for d in g[m]:
            if not d.startswith("engine.") or layer(d) is None:
                continue
            a, b = layer(m), layer(d)
            if a != b and LAYERS[b] >= LAYERS[a]:
                bad.append(f"{m} -> {d}")
    assert bad == []


def test_the_layer_rule_can_fail():
    assert layer("engine.run.runner") == "run" and layer("engine.core.kernels.forces") == "core"
    assert LAYERS[layer("engine.core.simulation")] >= LAYERS[layer("engine.model.scene")]


def modules_of_tests():
    """{'tests.test_x': path, ...} for every module of tests/ (conftest included)."""
    folder = os.path.join(ROOT, "tests")
    return {f"tests.{f[:-3]}": os.path.join(folder, f) for f in sorted(os.listdir(folder)) if f.endswith(".py")}


def private_imports(sources=None):
    """(module, 'package.name') for every `from X import _name` of a name from another package,
    the tests included (tests/ is a package of its own: every private name of engine/, render/ or
    tools/ it imports counts). `sources`: {module: text} to scan instead of the files."""
    out = []
    project = modules()
    if sources is None:
        sources = {name: open(path, encoding="utf-8").read()
                   for name, path in {**project, **modules_of_tests()}.items()}
    for name, text in sources.items():
        package = name if project.get(name, "").endswith("__init__.py") else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(text, name)):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                if node.module.split(".")[0] not in PACKAGES:
                    continue          # taichi, numpy, tests.* …
                src_pkg = node.module.rpartition(".")[0] if node.module in project else node.module
                for a in node.names:
                    if a.name.startswith("_") and src_pkg != package:
                        out.append((name, f"{node.module}.{a.name}"))
    return out


def test_no_private_name_is_imported_across_packages():
    assert private_imports() == []


# namedtuple's own methods: public API, underscored only so as not to clash with field names
NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_make", "_field_defaults"}
def private_attributes(source, module="tests.t"):
    """(module, 'obj._attr') for every use of a private attribute in a test: `x._y` where _y is not
    a dunder, x is not `self` or `cls`, and _y is not namedtuple API."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.endswith("__") \
                and node.attr not in NAMEDTUPLE_API \
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
            out.append((module, ast.unparse(node)))
    return out


def test_no_test_reads_a_private_attribute():
    found = {hit for name, path in modules_of_tests().items()
             for hit in private_attributes(open(path, encoding="utf-8").read(), name)}
    assert found == set()


def test_the_private_checks_can_fail():
    src = "import x\nx.pool._kept\nsim._broad_phase()\nself._ok\nt._replace(a=1)\nq.__class__\nbackend._ARCH = None\n"
    assert sorted(private_attributes(src)) == [("tests.t", "backend._ARCH"), ("tests.t", "sim._broad_phase"),
                                               ("tests.t", "x.pool._kept")]
    assert private_imports({"tests.test_t": "from render.mode_figure import _font, mode_figure\n"
                                             "from tests.test_effects import _helper\n",
                            "engine.core.x": "from engine.core.pool import _kept\n"}) == [
        ("tests.test_t", "render.mode_figure._font")]      # same package (engine.core): allowed


def test_commands_import_the_cli_helpers_never_the_cli():
    g = import_graph()
    assert not {m for m, deps in g.items() if "tools.cli" in deps}
