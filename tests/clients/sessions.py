"""The test side of the MAVSDK sessions: a session script against a real-time `lpv-fly`."""
import json
import subprocess
import sys
from pathlib import Path

from tests.stack.helpers import LiveStack


def run_session(tmp_path, script: Path, *stack_args: str, timeout_s: float = 240.0) -> dict:
    """`script` against a real-time `lpv-fly` on its offboard port; its STEP lines by name (the
    session's figures are printed: pytest -s shows them)."""
    stack = LiveStack(tmp_path, *stack_args, speed="1")
    try:
        url = f"udpin://127.0.0.1:{stack.info['offboard_port']}"
        res = subprocess.run([sys.executable, str(script), url], capture_output=True, text=True, timeout=timeout_s)
    finally:
        stack.stop()
    steps = {}
    for line in res.stdout.splitlines():
        if line.startswith("STEP "):
            name, _, data = line[5:].partition(" ")
            steps[name] = json.loads(data)
    print(json.dumps(steps, indent=1))
    assert res.returncode == 0, f"steps done: {list(steps)}\n{res.stdout[-2000:]}\n{res.stderr[-3000:]}"
    return steps
