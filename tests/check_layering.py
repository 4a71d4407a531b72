#!/usr/bin/env python3
"""Fails when a source file includes a project header from a folder its
folder may not use (tests/layering.txt), or when the declared graph has a
cycle. Usage: check_layering.py SOURCE_DIR. Prints every violation as
`file:line: folder 'a' may not include 'sddpg/b/...' (allowed: ...)`."""
import os
import re
import sys

INCLUDE = re.compile(r'^\s*#\s*include\s+"sddpg/([a-z_0-9]+)/([^"]+)"')
SOURCE_SUFFIXES = ('.h', '.cc', '.hpp', '.cpp')


def read_layering(path):
    rules = {}
    for number, raw in enumerate(open(path, encoding='utf-8'), 1):
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        if ':' not in line:
            sys.exit(f'{path}:{number}: expected "folder: deps", got "{line}"')
        name, deps = line.split(':', 1)
        rules[name.strip()] = deps.split()
    return rules


def find_cycle(rules):
    graph = {k: [d.split('/')[0] for d in v if d != '*'] for k, v in rules.items() if '/' not in k and '*' not in v}
    for k, v in rules.items():
        if k.endswith('/cli') and k[:-4] in graph:
            graph[k[:-4]] = graph[k[:-4]] + [d.split('/')[0] for d in v]
    state = {}

    def visit(node, path):
        state[node] = 'open'
        for dep in graph.get(node, []):
            if state.get(dep) == 'open':
                return path + [node, dep]
            if dep not in state:
                found = visit(dep, path + [node])
                if found:
                    return found
        state[node] = 'done'
        return None

    for node in graph:
        if node not in state:
            found = visit(node, [])
            if found:
                return found
    return None


def main():
    source_dir = sys.argv[1] if len(sys.argv) > 1 else '.'
    rules = read_layering(os.path.join(source_dir, 'tests', 'layering.txt'))
    cycle = find_cycle(rules)
    if cycle:
        print('layering: the declared folder graph has a cycle: ' + ' -> '.join(cycle))
        return 1
    top_folders = {k for k in rules if '/' not in k}
    # An include "sddpg/<name>/..." belongs to the folder that holds
    # include/sddpg/<name>/ (examples/nav holds sddpg/nav); names no folder
    # holds (the generated sddpg/ir/lnet_generated.h) are their folder's own.
    owner = {}
    for folder in top_folders:
        for root, dirs, _ in os.walk(os.path.join(source_dir, folder)):
            if os.path.basename(root) == 'sddpg' and os.path.basename(os.path.dirname(root)) == 'include':
                for name in dirs:
                    owner[name] = folder
    violations = []
    checked = 0
    for entry in sorted(os.listdir(source_dir)):
        full = os.path.join(source_dir, entry)
        if not os.path.isdir(full) or entry.startswith('.') or entry.startswith('build'):
            continue
        has_sources = any(f.endswith(SOURCE_SUFFIXES) for _, _, fs in os.walk(full) for f in fs)
        if not has_sources:
            continue
        if entry not in top_folders:
            violations.append(f'{entry}/: folder with sources is not declared in tests/layering.txt')
            continue
        for root, _, names in os.walk(full):
            for name in sorted(names):
                if not name.endswith(SOURCE_SUFFIXES):
                    continue
                path = os.path.join(root, name)
                rel = os.path.relpath(path, source_dir)
                allowed = set(rules[entry]) | {entry}
                stem = os.path.splitext(name)[0]
                if stem.endswith('_cli'):
                    allowed |= set(rules.get(entry + '/cli', []))
                checked += 1
                for number, line in enumerate(open(path, encoding='utf-8', errors='replace'), 1):
                    m = INCLUDE.match(line)
                    if not m:
                        continue
                    target = owner.get(m.group(1), m.group(1))
                    if '*' in allowed or target in allowed or f'{target}/{m.group(2)}' in allowed:
                        continue
                    violations.append(f"{rel}:{number}: folder '{entry}' may not include "
                                      f"'sddpg/{target}/...' (allowed: {' '.join(sorted(allowed))})")
    for v in violations:
        print(v)
    if violations:
        print(f'layering: {len(violations)} violation(s); the allowed graph is tests/layering.txt')
        return 1
    print(f'layering: {checked} files follow tests/layering.txt')
    return 0


if __name__ == '__main__':
    sys.exit(main())
