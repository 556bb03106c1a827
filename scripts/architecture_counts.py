"""Architecture counts of a source tree (the figures of the architecture issue's proof).

Usage: ``python scripts/architecture_counts.py [ROOT]`` (default: this repository).  Prints the
modules per folder of rig/ and pipeline/, the import cycles (strongly connected groups of two or
more modules in grimp's import graph, function-local imports included), the function-local
imports, the exception classes, and the diagnostics written to stderr outside ``rig/cli``.
"""

from __future__ import annotations

import ast
import sys
from collections import Counter
from pathlib import Path

import grimp


def import_cycles(graph) -> list[list[str]]:
    """Strongly connected groups of two or more modules (Tarjan's algorithm, iterative)."""
    index, low, on_stack, stack, groups = {}, {}, set(), [], []
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            module, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.find_modules_directly_imported_by(child)))))
                elif child in on_stack:
                    low[module] = min(low[module], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[module])
            if low[module] == index[module]:
                group = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group.append(member)
                    if member == module:
                        break
                if len(group) > 1:
                    groups.append(sorted(group))
    return groups


def main(root: Path) -> None:
    sys.path.insert(0, str(root))
    cycles = import_cycles(grimp.build_graph("rig", "pipeline"))
    per_folder, local_imports, exception_classes, stderr_writes = Counter(), 0, 0, 0
    for path in sorted([*root.joinpath("rig").rglob("*.py"), *root.joinpath("pipeline").rglob("*.py")]):
        rel = path.relative_to(root)
        per_folder[str(rel.parent)] += 1
        in_cli = rel.parts[:2] == ("rig", "cli") or rel.name.startswith("cli")
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                local_imports += sum(isinstance(n, ast.Import | ast.ImportFrom) for n in ast.walk(node))
            if isinstance(node, ast.ClassDef) and any(
                getattr(b, "id", getattr(b, "attr", "")).endswith(("Error", "Exception")) for b in node.bases
            ):
                exception_classes += 1
            if in_cli or not isinstance(node, ast.Call):
                continue
            func = node.func
            printed = isinstance(func, ast.Name) and func.id == "print" and any(k.arg == "file" for k in node.keywords)
            written = ast.unparse(func) == "sys.stderr.write"
            stderr_writes += printed or written
    print("modules per folder:", ", ".join(f"{k} {v}" for k, v in sorted(per_folder.items())))
    print(f"import cycles: {len(cycles)}")
    for group in cycles:
        print(f"  {len(group)} modules: {', '.join(group)}")
    print(f"function-local imports: {local_imports}")
    print(f"exception classes: {exception_classes}")
    print(f"stderr writes outside the command line (print(file=...), sys.stderr.write): {stderr_writes}")


if __name__ == "__main__":
    main(Path(sys.argv[1]).resolve() if len(sys.argv) > 1 else Path(__file__).resolve().parents[1])
