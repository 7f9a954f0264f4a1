#!/usr/bin/python3
"""bench/splice.py — puts generated tables into a Markdown file between markers.

usage: bench/splice.py DOC.md DIR
Every block  <!-- bench:NAME -->  ...  <!-- /bench:NAME -->  of DOC.md gets the contents
of DIR/NAME.md in place of what it held; blocks without a file are left as they are.
"""
import os
import re
import sys


def main():
    doc, folder = sys.argv[1], sys.argv[2]
    text = open(doc).read()

    def fill(m):
        name = m.group(1)
        path = os.path.join(folder, name + ".md")
        if not os.path.exists(path):
            return m.group(0)
        body = open(path).read().rstrip("\n")
        return "<!-- bench:%s -->\n%s\n<!-- /bench:%s -->" % (name, body, name)

    new = re.sub(r"<!-- bench:([\w-]+) -->.*?<!-- /bench:\1 -->", fill, text, flags=re.S)
    open(doc, "w").write(new)


main()
