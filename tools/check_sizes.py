#!/usr/bin/env python3
"""Checks the sizes of crates/core/src: no file over 800 lines and no function over 150
lines, unless docs/ARCHITECTURE.md §Sizes names it (as `path` for a file, `path` `fn name`
for a function) with its reason. Exit status 1 lists what is too long and not named there.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FILE_LIMIT = 800
FN_LIMIT = 150


def long_items(src: Path):
    """(relative path, function name or None, lines) of every file and function too long."""
    for path in sorted(src.rglob("*.rs")):
        rel = path.relative_to(ROOT).as_posix()
        lines = path.read_text().split("\n")
        if len(lines) > FILE_LIMIT:
            yield rel, None, len(lines)
        for i, line in enumerate(lines):
            m = re.match(r"^(\s*)(pub(\([a-z:]+\))? )?(const )?(unsafe )?fn (\w+)[^;]*$", line)
            if not m:
                continue
            indent = m.group(1)
            for j in range(i + 1, len(lines)):
                if lines[j] == indent + "}":
                    if j - i + 1 > FN_LIMIT:
                        yield rel, m.group(6), j - i + 1
                    break


def main() -> int:
    doc = (ROOT / "docs/ARCHITECTURE.md").read_text()
    sizes = doc.split("## Sizes", 1)[-1]
    missing = []
    for rel, fn, n in long_items(ROOT / "crates/core/src"):
        named = f"`{rel}`" in sizes and (fn is None or f"`fn {fn}`" in sizes)
        what = f"{rel}: fn {fn}" if fn else rel
        print(f"{'named' if named else 'NOT NAMED'}: {what} ({n} lines)")
        if not named:
            missing.append(what)
    if missing:
        print(
            f"check_sizes: {len(missing)} item(s) over {FILE_LIMIT} lines a file / {FN_LIMIT} a "
            "function and not named with a reason in docs/ARCHITECTURE.md §Sizes",
            file=sys.stderr,
        )
        return 1
    print(f"check_sizes: crates/core/src within {FILE_LIMIT} lines a file and {FN_LIMIT} a function, but for the items docs/ARCHITECTURE.md names")
    return 0


if __name__ == "__main__":
    sys.exit(main())
