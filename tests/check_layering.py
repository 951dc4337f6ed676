#!/usr/bin/env python3
"""Fails when the source tree's dependencies stop pointing one way.

Rules (docs/ARCHITECTURE.md): core/ includes no gRPC, no generated code and
nothing of api/, client/, server/, tools/ or tests/; api/ includes nothing of
client/ or server/; server/ includes nothing of client/; and no two folders
include each other, directly or through others.
    check_layering.py SOURCE_DIR
"""
import os
import re
import sys

INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]', re.M)


def unit_of_file(rel):
    """The folder a file belongs to, e.g. core/geometry, server, tools/sim."""
    parts = rel.split("/")
    if parts[0] in ("core", "tools", "tests", "client") and len(parts) > 2:
        return "/".join(parts[:2])
    return parts[0]


def unit_of_include(path, including_unit, core_dirs):
    """The folder an include names, or None for system/third-party headers."""
    parts = path.split("/")
    head = parts[0]
    if len(parts) == 1:
        return including_unit  # a sibling header
    if head in core_dirs:
        return "core/" + head
    if head in ("sim", "eval"):
        return "tools/" + head
    if head == "support":
        return "tests/support"
    if head in ("cairn", "grpc"):
        return "proto"
    if head in ("api", "server"):
        return head
    if head == "client":
        return "client" if len(parts) == 2 else "client/" + parts[1]
    return None


def main():
    root = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else ".")
    core_dirs = {d for d in os.listdir(os.path.join(root, "core")) if os.path.isdir(os.path.join(root, "core", d))}
    edges, problems = {}, []
    for top in ("core", "api", "server", "client", "tools", "bench", "tests"):
        for dirpath, _, files in os.walk(os.path.join(root, top)):
            for f in files:
                if not f.endswith((".h", ".cpp")):
                    continue
                rel = os.path.relpath(os.path.join(dirpath, f), root)
                unit = unit_of_file(rel)
                text = open(os.path.join(root, rel), encoding="utf-8", errors="replace").read()
                for kind, inc in INCLUDE.findall(text):
                    if top == "core" and inc.startswith(("grpcpp/", "grpc/", "cairn/")):
                        problems.append(f"{rel}: core/ includes gRPC or generated code ({inc})")
                    if kind != '"':
                        continue
                    target = unit_of_include(inc, unit, core_dirs)
                    if target is None or target == unit:
                        continue
                    if top == "core" and not target.startswith("core/"):
                        problems.append(f"{rel}: core/ includes {inc} ({target})")
                    if top == "api" and (target == "server" or target.startswith("client")):
                        problems.append(f"{rel}: api/ includes {inc} ({target})")
                    if top == "server" and target.startswith("client"):
                        problems.append(f"{rel}: server/ includes {inc} ({target})")
                    edges.setdefault(unit, {}).setdefault(target, rel)
    # Cycles between folders: a depth-first search over the include graph.
    state, stack = {}, []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in sorted(edges.get(u, {})):
            if state.get(v) == 1:
                cycle = stack[stack.index(v):] + [v]
                via = ", ".join(f"{a} -> {b} ({edges[a][b]})" for a, b in zip(cycle, cycle[1:]))
                problems.append("folders include each other: " + via)
            elif not state.get(v):
                visit(v)
        stack.pop()
        state[u] = 2

    for u in sorted(edges):
        if not state.get(u):
            visit(u)
    for p in problems:
        print(p)
    print(f"layering: {len(edges)} folders, {sum(len(v) for v in edges.values())} folder dependencies, "
          f"{len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
