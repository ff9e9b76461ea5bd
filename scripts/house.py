#!/usr/bin/env python3
"""The house's limits (issue 9), checked: run from the repository root, exits 1 on a breach.

- crates/cli/src holds at most 30 % of the workspace's non-test Rust lines (non-blank
  lines under crates/*/src, `#[cfg(test)]` items left out);
- no file under crates/*/src is over 600 lines, no function over 150;
- no module under crates/cli/src/cmd/ imports another command's module.

Brace matching is textual (braces in strings and comments count), which is close enough
for these limits.
"""
import os
import re
import sys

FN = re.compile(r'^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?fn\s+(\w+)')


def item_end(lines, i):
    """Index of the last line of the item starting at line i (brace-matched)."""
    depth, started = 0, False
    for j in range(i, len(lines)):
        s = lines[j]
        depth += s.count('{') - s.count('}')
        started = started or '{' in s
        if (started and depth <= 0) or (not started and s.strip().endswith(';')):
            return j
    return len(lines) - 1


def non_test_lines(lines):
    n, i = 0, 0
    while i < len(lines):
        if lines[i].strip().startswith('#[cfg(test)]'):
            i = item_end(lines, i + 1) + 1
            continue
        n += bool(lines[i].strip())
        i += 1
    return n


def main():
    problems, share = [], {}
    for crate in sorted(os.listdir('crates')):
        for d, _, files in os.walk(os.path.join('crates', crate, 'src')):
            for f in files:
                if not f.endswith('.rs'):
                    continue
                p = os.path.join(d, f)
                lines = open(p, encoding='utf-8').read().split('\n')
                share[crate] = share.get(crate, 0) + non_test_lines(lines)
                if len(lines) - 1 > 600:
                    problems.append(f'{p}: {len(lines) - 1} lines (at most 600)')
                for i, l in enumerate(lines):
                    m = FN.match(l)
                    if m and item_end(lines, i) - i + 1 > 150:
                        problems.append(f'{p}:{i + 1}: fn {m.group(6)} is '
                                        f'{item_end(lines, i) - i + 1} lines (at most 150)')
                if p.startswith(os.path.join('crates', 'cli', 'src', 'cmd')):
                    own = p.split(os.sep)[4].removesuffix('.rs')
                    for i, l in enumerate(lines):
                        for other in re.findall(r'crate::cmd::(\w+)', l):
                            if other != own:
                                problems.append(f'{p}:{i + 1}: command {own} imports command {other}')
    total = sum(share.values())
    for crate, n in share.items():
        print(f'{crate:8s} {n:6d} lines  {100 * n / total:5.1f} %')
    if share.get('cli', 0) > 0.30 * total:
        problems.append(f'crates/cli/src holds {100 * share["cli"] / total:.1f} % of the lines (at most 30 %)')
    for p in problems:
        print('house:', p)
    print('house: ok' if not problems else f'house: {len(problems)} problems')
    return 1 if problems else 0


if __name__ == '__main__':
    sys.exit(main())
