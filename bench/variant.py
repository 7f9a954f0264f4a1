#!/usr/bin/python3
"""bench/variant.py — a style with some fields replaced, for the benchmark scripts.

usage: bench/variant.py STYLE.json KEY=VALUE... > OUT.json
KEY is a top-level field or a dotted path (camera.zoom); VALUE is JSON (256, "bunny.obj",
true) or, failing that, a string. layers=N repeats the style's layers cyclically to N.
"""
import json
import sys


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    with open(sys.argv[1]) as f:
        style = json.load(f)
    for arg in sys.argv[2:]:
        key, _, text = arg.partition("=")
        try:
            value = json.loads(text)
        except ValueError:
            value = text
        if key == "layers" and isinstance(value, int):
            base = style["layers"]
            style["layers"] = [base[i % len(base)] for i in range(value)]
            continue
        node = style
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    json.dump(style, sys.stdout, indent=1)
    sys.stdout.write("\n")


main()
