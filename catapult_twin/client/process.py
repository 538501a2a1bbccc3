"""The twin as a child process on a private ROS domain: started, watched, stopped by its PID.

``TwinProcess`` runs ``python -m catapult_twin sim --ros-args --params-file <file>`` with DDS kept
on localhost (``domains.ros_environment``), its output in files (no pipe can fill up), and
stops it with SIGINT, then SIGKILL after a timeout. ``problems()`` says what went wrong: a
non-zero exit, a kill, a Python traceback in its output. Used by the pytest fixture and by
``catapult-twin scenario --start``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from ..plugin_api.events import SAFE
from . import domains

#: ``charge=`` choices: the compressor's real time, or ``charge.instant`` (ARMED at once).
CHARGE_MODES = ("real", "instant")
#: What a Python traceback starts with.
TRACEBACK = "Traceback (most recent call last)"
#: How long a stopped twin may take to exit after SIGINT before it is killed, s.
STOP_TIMEOUT = 10.0


def signal_then_kill(proc: subprocess.Popen, sig: int, timeout: float) -> bool:
    """Send ``sig`` to ``proc``'s PID (if it still runs), wait up to ``timeout`` s, then SIGKILL;
    True when it had to be killed."""
    if proc.poll() is not None:
        return False
    os.kill(proc.pid, sig)
    try:
        proc.wait(timeout=timeout)
        return False
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5.0)
        return True


class TwinStartError(RuntimeError):
    """The twin did not come up (exited, or no SAFE in time); the message has its stderr's tail."""


def _float_keys() -> set[str]:
    """Dotted keys whose ROS parameter is a double (a whole number must be sent as 80.0), from the
    twin's own tables: the physics (``model.config.SCHEMA``), the node's keys (``twin.keys.NODE_KEYS``),
    the faults (``twin.faults.FAULT_KEYS``) and the plug-ins' ``PARAMETERS`` (a float default)."""
    from ..model import config
    from ..plugin_api.observers import load_plugins
    from ..twin.faults import FAULT_KEYS
    from ..twin.keys import NODE_KEYS

    floats = {k.name for k in config.SCHEMA.values() if k.type is float}
    floats |= {k.name for k in NODE_KEYS if k.type is float}
    floats |= {k.name for k in FAULT_KEYS if type(k.default) is float}
    floats |= {spec.name for module in load_plugins() for spec in module.PARAMETERS if type(spec.default) is float}
    return floats


class TwinProcess:
    """One twin node as a child process.

    ``params``: dotted ROS parameters (``{"uav.mass": 80.0}``); ``node``: its name (``-r __node:=``);
    ``namespace``: its namespace (``-r __ns:=``, e.g. ``/pad7``: the node is ``/pad7/catapult``);
    ``params_files``: your own params files (e.g. a calibrated site configuration), read first:
    TwinProcess's own settings (time_scale, charge, mavlink, log) and ``params`` override them;
    ``domain``: ROS_DOMAIN_ID (default: one claimed with a lock file, released at ``stop``);
    ``mavlink_url``: the twin's ``mavlink.url`` (None: MAVLink off, so no datagram reaches a real
    ground station on 14550); ``time_scale``: node seconds per wall second; ``charge``: ``"real"``
    or ``"instant"`` (``charge.instant``); ``log_dir``: MCAP launch logs there (None: logging off);
    ``work_dir``: where the params file, stdout.txt, stderr.txt and ROS_HOME go (default: a temp dir).
    """

    def __init__(
        self,
        params: dict[str, Any] | None = None,
        *,
        node: str = "catapult",
        namespace: str = "",
        params_files: tuple[str | os.PathLike, ...] | list = (),
        domain: int | None = None,
        mavlink_url: str | None = None,
        time_scale: float = 1.0,
        charge: str = "real",
        log_dir: str | os.PathLike | None = None,
        work_dir: str | os.PathLike | None = None,
        python: str = sys.executable,
    ):
        if charge not in CHARGE_MODES:
            raise ValueError(f"charge={charge!r}: one of {', '.join(CHARGE_MODES)}")
        self.node = node.lstrip("/")
        self.namespace = "/" + namespace.strip("/") if namespace.strip("/") else ""
        self.node_name = f"{self.namespace}/{self.node}"
        self.mavlink_url = mavlink_url
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self.work_dir = Path(work_dir) if work_dir is not None else Path(tempfile.mkdtemp(prefix="catapult_twin_"))
        self.work_dir.mkdir(parents=True, exist_ok=True)
        self._own_domain = domain is None
        self.domain = domains.claim_domain() if domain is None else domain
        values: dict[str, Any] = {
            "time_scale": time_scale,
            "charge.instant": charge == "instant",
            "mavlink.enabled": mavlink_url is not None,
            "log.enabled": log_dir is not None,
        }
        if mavlink_url is not None:
            values["mavlink.url"] = mavlink_url
        if log_dir is not None:
            values["log.directory"] = str(Path(log_dir).resolve())
        values.update(params or {})
        floats = _float_keys()
        self.params = {
            k: float(v) if k in floats and isinstance(v, int) and not isinstance(v, bool) else v for k, v in values.items()
        }
        self.params_file = self.work_dir / "twin.params.yaml"
        self.params_file.write_text(yaml.safe_dump({"/**": {"ros__parameters": self.params}}, sort_keys=False))
        self.stdout_path = self.work_dir / "stdout.txt"
        self.stderr_path = self.work_dir / "stderr.txt"
        self.argv = [python, "-m", "catapult_twin", "sim", "--ros-args"]
        for path in params_files:  # a later file wins: ours last
            self.argv += ["--params-file", str(Path(path).resolve())]
        self.argv += ["--params-file", str(self.params_file)]
        self.argv += ["-r", f"__node:={self.node}"]
        if self.namespace:
            self.argv += ["-r", f"__ns:={self.namespace}"]
        self.env = domains.ros_environment(self.domain)
        self.env["ROS_HOME"] = str(self.work_dir / "ros_home")
        self.proc: subprocess.Popen | None = None
        self.returncode: int | None = None
        self.killed = False

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    def start(self) -> TwinProcess:
        """Start the child (returns at once; ``connect`` waits for it)."""
        with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
            self.proc = subprocess.Popen(self.argv, cwd=self.work_dir, env=self.env, stdout=out, stderr=err)
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def connect(self, timeout: float = 30.0, **client_kw: Any):
        """A TwinClient of this twin once it is up in SAFE; TwinStartError if it exits or ``timeout`` s pass."""
        from .twin_client import TwinClient, TwinError

        end = time.monotonic() + timeout
        client = TwinClient(self.node_name, domain=self.domain, localhost=True, connect_timeout=None, **client_kw)
        client.process = self
        try:
            while True:
                if not self.alive():
                    code = self.proc.wait() if self.proc is not None else None
                    raise TwinStartError(f"the twin {self.node_name} exited with status {code} at start:\n{self.stderr_tail()}")
                try:
                    client.wait_ready(min(0.5, max(0.0, end - time.monotonic())))
                    client.wait_for_state(SAFE, max(0.1, end - time.monotonic()))
                    return client
                except TwinError:
                    if time.monotonic() >= end:
                        raise TwinStartError(
                            f"the twin {self.node_name} (domain {self.domain}) was not up in SAFE within {timeout:g} s "
                            f"(last state seen: {client.state or 'none'}):\n{self.stderr_tail()}"
                        ) from None
        except BaseException:
            client.close()
            raise

    def stop(self, timeout: float = STOP_TIMEOUT) -> int | None:
        """SIGINT to our PID, wait up to ``timeout`` s, then SIGKILL; the exit status (None if killed)."""
        try:
            if self.proc is not None and signal_then_kill(self.proc, signal.SIGINT, timeout):
                self.killed = True
            if self.proc is not None:
                self.returncode = None if self.killed else self.proc.returncode
        finally:
            if self._own_domain:
                domains.release_domain(self.domain)
        return self.returncode

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace") if self.stdout_path.exists() else ""

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace") if self.stderr_path.exists() else ""

    def stderr_tail(self, chars: int = 4000) -> str:
        return self.stderr()[-chars:]

    def problems(self) -> list[str]:
        """What went wrong so far: an exit (non-zero, or any exit while it should still run), a
        kill after SIGINT, a Python traceback in its output. Empty when all is well."""
        found = []
        if self.killed:
            found.append(f"the twin {self.node_name} (PID {self.pid}) did not exit within {STOP_TIMEOUT:g} s of SIGINT; killed")
        elif self.proc is not None and self.proc.poll() is not None:
            code = self.proc.returncode
            if code != 0:
                found.append(f"the twin {self.node_name} (PID {self.pid}) exited with status {code}")
            elif self.returncode is None:
                found.append(f"the twin {self.node_name} (PID {self.pid}) exited (status 0) before it was stopped")
        for name, text in (("stderr", self.stderr()), ("stdout", self.stdout())):
            if TRACEBACK in text:
                found.append(f"the twin {self.node_name} printed a traceback on {name}:\n{text[text.index(TRACEBACK) :][-4000:]}")
        return found

    def __enter__(self) -> TwinProcess:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


class RawTwinProcess:
    """The twin node as a child process with exactly the ROS arguments given (none of
    ``TwinProcess``'s own settings), started and stopped by its PID: ``wait`` for it to end by
    itself, ``stop`` with any signal (SIGINT, then SIGKILL after ``timeout``), its stdout and
    stderr in files (no pipe can fill up)."""

    def __init__(
        self,
        domain: int,
        ros_args: list[str] | tuple[str, ...] = (),
        argv: list[str] | None = None,
        env: dict[str, str] | None = None,
        cwd: str | os.PathLike | None = None,
    ):
        """``ros_args`` go after ``--ros-args``; ``argv`` replaces the whole command if given;
        ``env`` adds to the localhost DDS environment of ``domain``; ``cwd`` default: ours."""
        self.domain = domain
        self.argv = argv or [sys.executable, "-m", "catapult_twin", "sim", "--ros-args", *ros_args]
        self.cwd = cwd
        self.env = domains.ros_environment(domain)
        if env:
            self.env.update(env)
        self._dir = tempfile.TemporaryDirectory(prefix="catapult_node_")
        self.stdout_path = Path(self._dir.name) / "stdout.txt"
        self.stderr_path = Path(self._dir.name) / "stderr.txt"
        self.proc: subprocess.Popen | None = None
        self.returncode: int | None = None

    @property
    def pid(self) -> int:
        return self.proc.pid

    def start(self) -> RawTwinProcess:
        self._out = open(self.stdout_path, "wb")
        self._err = open(self.stderr_path, "wb")
        self.proc = subprocess.Popen(self.argv, cwd=self.cwd, env=self.env, stdout=self._out, stderr=self._err)
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def wait(self, timeout: float) -> int:
        """Wait for the process to end by itself; its exit status."""
        self.returncode = self.proc.wait(timeout=timeout)
        return self.returncode

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send ``sig`` to our PID, wait up to ``timeout`` s, then SIGKILL; the exit status."""
        if self.proc is None:
            return 0
        if signal_then_kill(self.proc, sig, timeout):
            self.returncode = None
            self._close()
            raise AssertionError(f"node PID {self.proc.pid} did not exit within {timeout} s of signal {sig}; killed.\n{self.stderr()}")
        self.returncode = self.proc.returncode
        self._close()
        return self.returncode

    def _close(self) -> None:
        for f in (getattr(self, "_out", None), getattr(self, "_err", None)):
            if f is not None and not f.closed:
                f.close()

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace") if self.stderr_path.exists() else ""

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace") if self.stdout_path.exists() else ""

    def __enter__(self) -> RawTwinProcess:
        return self.start()

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.stop()
        finally:
            if exc_type is not None:  # shown by pytest with the failure
                print(f"--- node {self.argv[3:]} stderr ---\n{self.stderr()[-6000:]}")
            self._dir.cleanup()
