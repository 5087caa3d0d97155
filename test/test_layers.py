"""The package as one-way layers (issue 10): no import cycle, no import upwards, no private name used across modules.

Every module of ``bearing_ros/`` is parsed with ``ast`` (nothing is imported); every ``import`` and ``from ...
import`` counts, at module level or inside a function. Layers (arrows point down only)::

    cli, nodes  ->  rotor, recording, figures  ->  monitor  ->  model
                    validation  ->  model

Checks: (a) the import graph of ``bearing_ros`` has no cycle; (b) no module imports a layer above its own, and only
``nodes`` and ``cli`` import rclpy or the ROS message packages; (c) no module uses a private module-level name
(``_name``) of another ``bearing_ros`` module, by ``from X import _name`` or ``X._name``.

:data:`KNOWN_OFFENDERS_TO_REMOVE` would list what still breaks these rules (a listed offence that no longer
occurs fails too); it is empty.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "bearing_ros"
ROOT = Path(__file__).resolve().parent.parent / PACKAGE

#: Offences tolerated for now: ("cycle", "a -> b -> ... -> a"), ("layer", "importer -> imported"),
#: ("private", "importer uses module._name").
KNOWN_OFFENDERS_TO_REMOVE: frozenset = frozenset()

#: Layer of a module: its first package below ``bearing_ros`` (``model``, ``recording``, ...).
#: Which layers each layer may import (a layer absent from the table is not restricted, apart from the rules on
#: ``model`` and on ROS below).
ALLOWED = {
    "model": {"model"},
    "monitor": {"monitor", "model"},
    "validation": {"validation", "model"},
    "figures": {"figures", "monitor", "model", "validation"},
    "recording": {"recording", "monitor", "model"},
    "rotor": {"rotor", "recording", "monitor", "model"},
}
#: Layers above ``model`` (model imports none of them).
ABOVE_MODEL = {"monitor", "recording", "nodes", "cli", "figures", "validation", "events", "fleet", "rotor"}
#: rclpy and the ROS packages only ``nodes`` and ``cli`` may import.
ROS_PACKAGES = {"rclpy", "rcl_interfaces", "rosgraph_msgs", "builtin_interfaces", "std_msgs", "sensor_msgs",
                "geometry_msgs", "diagnostic_msgs", "rosidl_runtime_py", "rosbag2_py", "launch", "launch_ros"}
ROS_LAYERS = {"nodes", "cli"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}
TREES = {name: ast.parse(path.read_text(), str(path)) for name, path in MODULES.items()}


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _layer(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else ""


def _resolve(importer: str, node: ast.ImportFrom) -> str:
    """Absolute module name of ``from <module> import ...`` in ``importer``."""
    if not node.level:
        return node.module or ""
    base = importer.split(".")
    if not _is_package(importer):
        base = base[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(name: str):
    """(imported module, names imported from it or None, line) for every import of module ``name``."""
    for node in ast.walk(TREES[name]):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, None, node.lineno
        elif isinstance(node, ast.ImportFrom):
            yield _resolve(name, node), [a.name for a in node.names], node.lineno


def _internal_targets(name: str):
    """bearing_ros modules imported by ``name`` (``from pkg import mod`` counts as importing ``pkg.mod``)."""
    for module, names, _ in _imports(name):
        if module in MODULES:
            yield module
            for imported in names or ():
                if f"{module}.{imported}" in MODULES:
                    yield f"{module}.{imported}"
        elif module.startswith(PACKAGE + "."):
            # a module that does not exist (stale import): the nearest existing parent
            while module and module not in MODULES:
                module = module.rpartition(".")[0]
            if module:
                yield module


GRAPH = {name: sorted(set(_internal_targets(name)) - {name}) for name in MODULES}


def _cycles(graph: dict[str, list[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each as a closed path through it."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_shortest_cycle(graph, component[0], set(component)) for component in out]


def _shortest_cycle(graph, start, members) -> list[str]:
    """Shortest closed path start -> ... -> start inside ``members`` (breadth first)."""
    previous, frontier = {start: None}, [start]
    while frontier:
        following = []
        for v in frontier:
            for w in graph[v]:
                if w == start:
                    path = [v]
                    while previous[path[-1]] is not None:
                        path.append(previous[path[-1]])
                    return path[::-1] + [start]
                if w in members and w not in previous:
                    previous[w] = v
                    following.append(w)
        frontier = following
    raise AssertionError(f"{start} is on no cycle")


def _cycle_offences() -> set:
    return {("cycle", " -> ".join(path)) for path in _cycles(GRAPH)}


def _layer_offences() -> set:
    found = set()
    for name in MODULES:
        layer = _layer(name)
        for target in GRAPH[name]:
            target_layer = _layer(target)
            if not target_layer or target_layer == layer:
                continue
            if layer == "model" and target_layer in ABOVE_MODEL:
                found.add(("layer", f"{name} -> {target}"))
            elif layer in ALLOWED and target_layer not in ALLOWED[layer]:
                found.add(("layer", f"{name} -> {target}"))
        if layer not in ROS_LAYERS:
            for module, _, line in _imports(name):
                if module.split(".")[0] in ROS_PACKAGES:
                    found.add(("layer", f"{name} -> {module}"))
    return found


def _private(attr: str) -> bool:
    return attr.startswith("_") and not (attr.startswith("__") and attr.endswith("__"))


def _dotted(node: ast.AST) -> str | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return None


def _private_offences() -> set:
    found = set()
    for name, tree in TREES.items():
        aliases = {}                    # local name -> bearing_ros module it is bound to
        for module, names, _ in _imports(name):
            if names is None:
                continue
            if module in MODULES and module != name:
                for imported in names:
                    if _private(imported) and f"{module}.{imported}" not in MODULES:
                        found.add(("private", f"{name} uses {module}.{imported}"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in MODULES:
                        aliases[alias.asname or alias.name.split(".")[0]] = alias.asname and alias.name or \
                            alias.name.split(".")[0]
            elif isinstance(node, ast.ImportFrom):
                module = _resolve(name, node)
                for alias in node.names:
                    if f"{module}.{alias.name}" in MODULES:
                        aliases[alias.asname or alias.name] = f"{module}.{alias.name}"
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and _private(node.attr):
                dotted = _dotted(node.value)
                if dotted is None:
                    continue
                head, _, rest = dotted.partition(".")
                if head not in aliases:
                    continue
                module = aliases[head] + ("." + rest if rest else "")
                if module in MODULES and module != name:
                    found.add(("private", f"{name} uses {module}.{node.attr}"))
    return found


def _offences() -> set:
    return _cycle_offences() | _layer_offences() | _private_offences()


def test_the_graph_sees_the_package():
    assert {"bearing_ros.model.quasi_static", "bearing_ros.model.closures", "bearing_ros.recording.mcap_format",
            "bearing_ros.validation", "bearing_ros.figures"} <= set(MODULES)
    assert "bearing_ros.model.solution" in GRAPH["bearing_ros.model.closures"]
    # function-level and relative imports count
    assert "bearing_ros.model.load_distribution" in GRAPH["bearing_ros.model.quasi_static"]


@pytest.mark.parametrize("kind", ["cycle", "layer", "private"])
def test_no_new_offence(kind):
    new = sorted(o[1] for o in _offences() - KNOWN_OFFENDERS_TO_REMOVE if o[0] == kind)
    assert not new, f"{kind} offences: " + "; ".join(new)


def test_known_offenders_are_still_offending():
    """An entry of KNOWN_OFFENDERS_TO_REMOVE that no longer occurs is to be removed from it."""
    gone = sorted(" ".join(o) for o in KNOWN_OFFENDERS_TO_REMOVE - _offences())
    assert not gone, "fixed, remove from KNOWN_OFFENDERS_TO_REMOVE: " + "; ".join(gone)


def test_the_checks_catch_offences():
    """The checks themselves, on a made-up graph and made-up sources."""
    assert _cycles({"a": ["b"], "b": ["c"], "c": ["a"], "d": ["a"]}) == [["a", "b", "c", "a"]]
    assert _cycles({"a": ["b"], "b": []}) == []
    tree = ast.parse("from bearing_ros.model import accel_map\nx = accel_map._secret\n")
    node = next(n for n in ast.walk(tree) if isinstance(n, ast.Attribute))
    assert _dotted(node.value) == "accel_map" and _private(node.attr) and not _private("__name__")
