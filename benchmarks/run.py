"""Run every benchmark script (benchmarks/bench_*.py) in turn; each writes bench-out/<area>.json.

python benchmarks/run.py [AREA ...]   # e.g. 'bank rig'; default: all
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    wanted = set(sys.argv[1:])
    scripts = sorted(HERE.glob("bench_*.py"))
    failed = []
    for script in scripts:
        area = script.stem.removeprefix("bench_")
        if wanted and area not in wanted:
            continue
        print(f"\n=== {area} ({script.name}) ===", flush=True)
        if subprocess.run([sys.executable, str(script)], check=False).returncode != 0:
            failed.append(area)
    if failed:
        print(f"\nfailed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
