"""A live SITL stack for tests: `lpv-fly` as a subprocess on free loopback ports, its READY line
parsed, stopped by PID; plus a bounded subprocess runner for the gcs scripts."""
from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
READY_PREFIX = "lpv-fly: READY "
START_TIMEOUT_S = 180.0  # a first gain synthesis without cache can take a while


def pid_running(pid: int) -> bool:
    """True if `pid` exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state != "Z"


def wait_gone(pids, timeout_s: float = 15.0) -> list[int]:
    """The PIDs still running after up to `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    alive = list(pids)
    while alive and time.monotonic() < deadline:
        alive = [p for p in alive if pid_running(p)]
        time.sleep(0.1)
    return alive


class LiveStack:
    """`lpv-fly` with every port 0 (free ports) and its own params file."""

    def __init__(self, tmp_path: Path, *extra: str, speed: str = "max", command: list[str] | None = None):
        self.params_file = tmp_path / "ap-params.json"
        argv = [sys.executable, "-m", "stack.cli", "--speed", speed, "--params-file", str(self.params_file),
                "--gcs-port", "0", "--offboard-port", "0", "--gcs-local-port", "0", "--offboard-local-port", "0",
                "--plant-port", "0", *extra]
        if command:
            argv += ["--", *command]
        self.proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.lines: list[str] = []
        self._q: queue.Queue[str | None] = queue.Queue()
        self._err: list[str] = []
        threading.Thread(target=self._read, args=(self.proc.stdout, True), daemon=True).start()
        threading.Thread(target=self._read, args=(self.proc.stderr, False), daemon=True).start()
        self.info: dict = {}
        line = self.wait_line(READY_PREFIX, START_TIMEOUT_S)
        if line is None:
            self.stop()
            raise RuntimeError("lpv-fly did not get ready:\n" + self.output())
        self.info = json.loads(line[len(READY_PREFIX):])

    def _read(self, stream, is_stdout: bool) -> None:
        for line in stream:
            (self.lines if is_stdout else self._err).append(line.rstrip("\n"))
            if is_stdout:
                self._q.put(line.rstrip("\n"))
        if is_stdout:
            self._q.put(None)

    def wait_line(self, prefix: str, timeout_s: float) -> str | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self._q.get(timeout=0.2)
            except queue.Empty:
                continue
            if line is None:
                return None
            if line.startswith(prefix):
                return line
        return None

    @property
    def gcs_url(self) -> str:
        return f"udpin:127.0.0.1:{self.info['gcs_port']}"

    @property
    def offboard_url(self) -> str:
        return f"udpin:127.0.0.1:{self.info['offboard_port']}"

    @property
    def child_pids(self) -> list[int]:
        return [self.info["pids"]["plant"], self.info["pids"]["autopilot"]]

    def output(self) -> str:
        return "\n".join(self.lines) + "\n--- stderr ---\n" + "\n".join(self._err[-50:])

    def wait(self, timeout_s: float = 30.0) -> int | None:
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig: int = signal.SIGTERM, timeout_s: float = 30.0) -> int:
        """Signal the launcher by PID and wait; SIGKILL the launcher and its children on timeout."""
        if self.proc.poll() is None:
            os.kill(self.proc.pid, sig)
            if self.wait(timeout_s) is None:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=10)
        for pid in self.info.get("pids", {}).values():
            if pid != self.proc.pid and pid_running(pid):
                os.kill(pid, signal.SIGKILL)
        time.sleep(0.2)  # let the reader threads take the last lines
        return self.proc.returncode


def run_script(script: str, *args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    """`python gcs_scripts/<script> args...` with a timeout (raises subprocess.TimeoutExpired)."""
    return subprocess.run([sys.executable, str(ROOT / "gcs_scripts" / script), *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout_s)
