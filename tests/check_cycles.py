"""Is there an import cycle in the acvsdps package?  ``python tests/check_cycles.py`` (``make lint`` runs it).

import-linter's layers contract (``pyproject.toml``) sees only imports between layers, not a cycle inside one
(``analysis.episodes -> analysis.evaluation -> analysis.curves -> analysis.episodes``).  This check builds the
package's import graph with grimp (which import-linter is built on): every import counts, those inside functions
too, except those under ``if TYPE_CHECKING:`` (as in import-linter's configuration).  Each strongly connected
group of modules is one cycle, printed on one line as its shortest loop through its first module, with the line
of each import (``a (line 12) -> b (line 40) -> a``: line 12 of ``a`` imports ``b``); the exit code is 1 if there
is any, else 0.
"""

from __future__ import annotations

import sys
from collections import deque
from pathlib import Path

import grimp

PACKAGE = "acvsdps"


def import_graph(package: str = PACKAGE) -> tuple[dict[str, set[str]], grimp.ImportGraph]:
    """Each module of ``package`` and the modules of ``package`` it imports; and grimp's graph (for the lines)."""
    graph = grimp.build_graph(package, exclude_type_checking_imports=True, cache_dir=None)
    return {m: set(graph.find_modules_directly_imported_by(m)) for m in graph.modules}, graph


def strongly_connected(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of ``edges`` that hold a cycle (more than one module, or a module that
    imports itself), each sorted, in sorted order (Tarjan's algorithm, without recursion)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1 or v in edges[v]:
                        out.append(sorted(comp))
    return sorted(out)


def shortest_loop(edges: dict[str, set[str]], component: list[str]) -> list[str]:
    """The shortest path from the component's first module back to itself, inside the component."""
    start, inside = component[0], set(component)
    if start in edges[start]:
        return [start, start]
    before: dict[str, str] = {}
    todo = deque([start])
    while todo:
        v = todo.popleft()
        for w in sorted(edges[v] & inside):
            if w == start:
                path = [v]
                while path[-1] != start:
                    path.append(before[path[-1]])
                return [*reversed(path), start]
            if w not in before:
                before[w] = v
                todo.append(w)
    raise AssertionError(f"no loop through {start} in its own component")  # a component always has one


def describe(graph, loop: list[str], component: list[str]) -> str:
    """One line: the loop's modules, each with the line that imports the next."""
    parts = []
    for a, b in zip(loop, loop[1:]):
        lines = sorted({d["line_number"] for d in graph.get_import_details(importer=a, imported=b)})
        parts.append(f"{a} (line {', '.join(map(str, lines))})")
    text = " -> ".join([*parts, loop[-1]])
    others = sorted(set(component) - set(loop))
    return text + (f"; the same cycle also holds {', '.join(others)}" if others else "")


def main() -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout's package, as the tests import it
    edges, graph = import_graph()
    components = strongly_connected(edges)
    for comp in components:
        print(f"import cycle: {describe(graph, shortest_loop(edges, comp), comp)}")
    if components:
        print(f"{len(components)} import cycle(s) in {PACKAGE}: move what the modules share into a module below them", file=sys.stderr)
        return 1
    print(f"no import cycle in {PACKAGE} ({len(edges)} modules; imports inside functions counted, TYPE_CHECKING imports not)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
