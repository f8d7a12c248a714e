#!/usr/bin/python3
"""The layers the build keeps: data flows drivers -> perception -> fusion -> outputs.

Two checks, each naming what breaks it:
- includes: every #include "<folder>/..." in the product's folders is one its layer may use (the
  table below); a file outside its allowance fails with the file, the line and the rule;
- libraries: `cmake --graphviz` of a scratch configuration gives the link graph of the rhpos_*
  libraries; it must be a DAG (no cycle), and perception must link no library above it.
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile

# Folder -> include prefixes it may use. perception is pure (nothing above it); fusion uses
# perception's types; config translates the file into the layers' parameter structs, so it may
# include their *_params.hpp headers; drivers carry fusion's and perception's data types.
ALLOWED = {
    "perception": ["perception/"],
    "fusion": ["fusion/", "perception/"],
    "config": ["config/", "fusion/filter_params.hpp", "fusion/ins_plausibility_params.hpp",
               "fusion/localizer_params.hpp", "perception/target_params.hpp"],
    "drivers": ["drivers/", "config/", "fusion/", "perception/scan.hpp", "perception/target_fix.hpp"],
    "daemon": ["daemon/", "drivers/", "config/", "fusion/", "perception/", "tools/cli/"],
}
# Known exceptions to the table, each a debt with its reason: none today, and a new one fails the test.
EXCEPTIONS = set()
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')
# A library never links one above it.
FORBIDDEN_LINKS = {
    "rhpos_perception": {"rhpos_fusion", "rhpos_config", "rhpos_lidar", "rhpos_ins", "rhpos_daemon_runtime"},
    "rhpos_fusion": {"rhpos_lidar", "rhpos_ins", "rhpos_daemon_runtime", "rhpos_replay", "rhpos_simulator"},
}


def check_includes(source, failures):
    for folder, allowed in ALLOWED.items():
        for root, _, files in os.walk(os.path.join(source, folder)):
            for name in sorted(files):
                if not name.endswith((".cpp", ".hpp", ".h")):
                    continue
                path = os.path.join(root, name)
                rel = os.path.relpath(path, source)
                with open(path, encoding="utf-8") as f:
                    for n, line in enumerate(f, 1):
                        m = INCLUDE.match(line)
                        if not m or "/" not in m.group(1):
                            continue
                        inc = m.group(1)
                        if any(inc == a or (a.endswith("/") and inc.startswith(a)) for a in allowed):
                            continue
                        if (rel, inc) in EXCEPTIONS:
                            continue
                        failures.append(f"{rel}:{n}: includes \"{inc}\", but {folder}/ may include only "
                                        f"{', '.join(allowed)}")


def link_graph(cmake, source):
    with tempfile.TemporaryDirectory(prefix="rhpos_layers_") as tmp:
        dot = os.path.join(tmp, "graph.dot")
        r = subprocess.run([cmake, "-S", source, "-B", os.path.join(tmp, "b"), "-G", "Ninja", f"--graphviz={dot}",
                            "-DRHPOS_BENCHMARKS=OFF"], capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"FAIL: cmake configure for the link graph failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
        text = open(dot).read()
    names = dict(re.findall(r'"(node\d+)"\s*\[\s*label\s*=\s*"([^"]+)"', text))
    edges = {}
    for a, b in re.findall(r'"(node\d+)"\s*->\s*"(node\d+)"', text):
        na, nb = names.get(a, a), names.get(b, b)
        if na.startswith("rhpos_") and nb.startswith("rhpos_"):
            edges.setdefault(na, set()).add(nb)
    return edges


def find_cycle(edges):
    state, stack = {}, []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(edges.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                c = visit(m)
                if c:
                    return c
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(edges):
        if n not in state:
            c = visit(n)
            if c:
                return c
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--source", required=True)
    ap.add_argument("--cmake", default="cmake")
    args = ap.parse_args()
    failures = []
    check_includes(args.source, failures)
    edges = link_graph(args.cmake, args.source)
    if "rhpos_perception" not in edges and "rhpos_fusion" not in edges:
        failures.append(f"the link graph names neither rhpos_perception nor rhpos_fusion: {sorted(edges)}")
    cycle = find_cycle(edges)
    if cycle:
        failures.append("the libraries link in a cycle: " + " -> ".join(cycle))
    for lib, above in FORBIDDEN_LINKS.items():
        bad = sorted(edges.get(lib, set()) & above)
        if bad:
            failures.append(f"{lib} links {', '.join(bad)}, a layer above it")
    for a in sorted(edges):
        print(f"{a} -> {', '.join(sorted(edges[a]))}")
    for f in failures:
        print("FAIL: " + f)
    if failures:
        sys.exit(1)
    print(f"ok: includes within their layers; {len(edges)} libraries link as a DAG")


if __name__ == "__main__":
    main()
