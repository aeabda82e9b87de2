"""Run every benchmark in bench/ (each bench/*.py but this one and the helpers) in turn; exit non-zero if any
failed."""
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
HELPERS = {'machine.py'}   # modules the benchmarks import, not benchmarks


def main() -> int:
    failed = []
    for script in sorted(p for p in HERE.glob('*.py') if p.name not in HELPERS | {Path(__file__).name}):
        print(f'=== {script.relative_to(HERE.parent)}', flush=True)
        if subprocess.run([sys.executable, str(script)], cwd=HERE.parent).returncode != 0:
            failed.append(script.name)
    if failed:
        print(f'failed: {", ".join(failed)}')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
