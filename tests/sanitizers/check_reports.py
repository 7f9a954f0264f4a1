"""Fails when AddressSanitizer or UndefinedBehaviorSanitizer wrote any report into the
folder given (their log_path, set for every test by tests/sanitizers/sanitizers.cmake),
printing each one. Runs after every other test of the sanitizer tree.
With --clear: empties (creates) the folder instead, before the first test."""
import os
import shutil
import sys

if sys.argv[1] == "--clear":
    shutil.rmtree(sys.argv[2], ignore_errors=True)
    os.makedirs(sys.argv[2])
    sys.exit(0)
folder = sys.argv[1]
reports = sorted(os.listdir(folder)) if os.path.isdir(folder) else []
for name in reports:
    with open(os.path.join(folder, name), errors="replace") as f:
        print("==== %s\n%s" % (name, f.read()))
if reports:
    print("%d sanitizer report(s) in %s" % (len(reports), folder))
    sys.exit(1)
print("no sanitizer reports in %s" % folder)
