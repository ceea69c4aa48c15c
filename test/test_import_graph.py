"""
The package's import graph: no cycle, and the library never imports a program.

Every ``import`` counts, at module level or inside a function (a lazy import still ties the two
modules together); a package's own ``__init__`` importing its modules is not a cycle.
"""

import ast
from pathlib import Path

import gnn_rl_nav

PACKAGE = Path(gnn_rl_nav.__file__).resolve().parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def import_graph() -> dict[str, set[str]]:
    """Map each module to the package modules it imports (at top level or in a function)."""
    files = {_module_name(p): p for p in PACKAGE.rglob('*.py')}
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        is_pkg = path.name == '__init__.py'
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ''
                if node.level:  # relative: from the module's own package
                    anchor = name.split('.') if is_pkg else name.split('.')[:-1]
                    anchor = anchor[:len(anchor) - node.level + 1]
                    base = '.'.join(anchor + ([base] if base else []))
                targets = [base] + [f'{base}.{a.name}' for a in node.names]
            for target in targets:
                # the module itself, or the nearest package above it that is in the tree
                while target and target not in files:
                    target = target.rpartition('.')[0]
                if target and target != name and target.startswith('gnn_rl_nav'):
                    graph[name].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_import_graph__finds_a_cycle_when_there_is_one():
    assert cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == [['a', 'b', 'c']]
    assert cycles({'a': {'b'}, 'b': set()}) == []


def test_import_graph__no_module_imports_one_that_imports_it_back():
    graph = import_graph()
    assert 'gnn_rl_nav.apps.launch' in graph['gnn_rl_nav.apps.fleet']  # the walk sees imports
    found = cycles(graph)
    assert not found, 'import cycles: ' + '; '.join(' <-> '.join(c) for c in found)


def test_import_graph__library_code_never_imports_a_program():
    graph = import_graph()
    library = [m for m in graph if not m.startswith(('gnn_rl_nav.apps', 'gnn_rl_nav.cli'))]
    offenders = {m: sorted(t for t in graph[m] if t.startswith('gnn_rl_nav.apps'))
                 for m in library}
    assert not {m: t for m, t in offenders.items() if t}, offenders
