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

# Folder -> include prefixes it may use; a prefix starting with "!" is refused even where a broader
# one allows it. A file takes the rule of the deepest folder listed that holds it.
# - perception: the pure extraction, nothing above it (not even the perception stage);
# - perception/stage: the stage the perception thread runs, over the extraction;
# - fusion: the pure filters, nothing of perception, the localizer or the configuration;
# - fusion/localizer: the localizer the ESKF thread runs, over the filters and the perception stage;
# - config: translates the file into the layers' parameter structs (their *_params.hpp headers, and
#   the frames' conventions for the units' mountings);
# - drivers carry the filters' and perception's data types.
ALLOWED = {
    "perception": ["!perception/stage/", "perception/"],
    "perception/stage": ["perception/"],
    "fusion": ["!fusion/localizer/", "fusion/"],
    "fusion/localizer": ["fusion/", "perception/"],
    "config": ["config/", "fusion/filter_params.hpp", "fusion/ins_plausibility_params.hpp", "fusion/frames.hpp",
               "fusion/localizer/localizer_params.hpp", "fusion/guidance/design_params.hpp",
               "fusion/guidance/alignment.hpp", "fusion/guidance/cross_section.hpp", "fusion/guidance/boom.hpp", "perception/target_params.hpp",
               "perception/stage/perception_stage_params.hpp"],
    "drivers": ["drivers/", "config/", "!fusion/localizer/", "fusion/", "perception/scan.hpp",
                "perception/target_fix.hpp"],
    "daemon": ["daemon/", "drivers/", "config/", "fusion/", "perception/", "tools/cli/"],
}
# Known exceptions to the table, each a debt with its reason: none today, and a new one fails the test.
EXCEPTIONS = set()
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')
# A library never links one above it.
ABOVE_FUSION = {"rhpos_config", "rhpos_lidar", "rhpos_ins", "rhpos_daemon_runtime", "rhpos_daemon", "rhpos_replay",
                "rhpos_simulator"}
FORBIDDEN_LINKS = {
    "rhpos_perception": {"rhpos_perception_stage", "rhpos_fusion", "rhpos_localizer"} | ABOVE_FUSION,
    "rhpos_perception_stage": {"rhpos_fusion", "rhpos_localizer"} | ABOVE_FUSION,
    "rhpos_fusion": {"rhpos_perception", "rhpos_perception_stage", "rhpos_localizer"} | ABOVE_FUSION,
    "rhpos_localizer": ABOVE_FUSION,
}


def matches(inc, prefix):
    return inc == prefix or (prefix.endswith("/") and inc.startswith(prefix))


def include_allowed(inc, allowed):
    for a in allowed:
        if a.startswith("!"):
            if matches(inc, a[1:]):
                return False
        elif matches(inc, a):
            return True
    return False


def rule_folder(rel):
    """The deepest folder of ALLOWED that holds the file at `rel`."""
    best = None
    for folder in ALLOWED:
        if rel.startswith(folder + "/") and (best is None or len(folder) > len(best)):
            best = folder
    return best


def check_includes(source, failures):
    top = {folder.split("/")[0] for folder in ALLOWED}
    for t in sorted(top):
        for root, _, files in os.walk(os.path.join(source, t)):
            for name in sorted(files):
                if not name.endswith((".cpp", ".hpp", ".h")):
                    continue
                path = os.path.join(root, name)
                rel = os.path.relpath(path, source)
                folder = rule_folder(rel)
                allowed = ALLOWED[folder]
                with open(path, encoding="utf-8") as f:
                    for n, line in enumerate(f, 1):
                        m = INCLUDE.match(line)
                        if not m or "/" not in m.group(1):
                            continue
                        inc = m.group(1)
                        if include_allowed(inc, allowed) or (rel, inc) in EXCEPTIONS:
                            continue
                        failures.append(f"{rel}:{n}: includes \"{inc}\", but {folder}/ may include only "
                                        f"{', '.join(allowed)}")


def check_source_lists(source, failures):
    """Every target lists its sources: a glob would take in a file dropped into the wrong folder."""
    for root, dirs, files in os.walk(source):
        dirs[:] = [d for d in dirs if not d.startswith(("build", ".")) and d != "tests"]
        if "CMakeLists.txt" not in files:
            continue
        path = os.path.join(root, "CMakeLists.txt")
        with open(path, encoding="utf-8") as f:
            for n, line in enumerate(f, 1):
                if re.match(r"\s*file\s*\(\s*GLOB", line) and re.search(r"\.(cpp|hpp)", line):
                    failures.append(f"{os.path.relpath(path, source)}:{n}: globs source files; list them")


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
    check_source_lists(args.source, failures)
    edges = link_graph(args.cmake, args.source)
    for lib in ("rhpos_perception_stage", "rhpos_localizer"):
        if lib not in edges:
            failures.append(f"the link graph has no {lib} (expected the layer's own library): {sorted(edges)}")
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
