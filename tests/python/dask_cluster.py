"""A real Dask cluster on 127.0.0.1 for the sweep tests: `dask scheduler` and `dask worker
--nworkers N` as separate processes, started as a worker host would run them: an interpreter
that has fmpy, numpy and distributed but not this repository (no qcar, no PYTHONPATH, the
working directory outside the checkout). Every process is stopped afterwards, and every wait is
bounded."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import sysconfig
import time
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def worker_python(where: Path) -> Path:
    """A venv whose only packages are the project venv's site-packages, added by a plain path
    line: the .pth files there (the editable install of qcar among them) are not run, so this
    interpreter has fmpy, numpy and distributed, and no qcar."""
    env_dir = where / "worker-venv"
    if not (env_dir / "bin" / "python").exists():
        venv.EnvBuilder(with_pip=False, symlinks=True).create(env_dir)
        purelib = Path(
            subprocess.run(
                [str(env_dir / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout.strip()
        )
        (purelib / "project-packages.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return env_dir / "bin" / "python"


def clean_env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env.update(extra)
    return env


class Cluster:
    """A scheduler and one `dask worker` command with `nworkers` processes."""

    def __init__(self, where: Path, nworkers: int = 2, nanny: bool = True, env: dict | None = None):
        self.where = where
        self.where.mkdir(parents=True, exist_ok=True)
        self.python = worker_python(where.parent)
        self.env = env or clean_env()
        self.procs: list[subprocess.Popen] = []
        self.logs = []
        self.nworkers = nworkers
        file = where / "scheduler.json"
        file.unlink(missing_ok=True)
        self._start(
            "scheduler",
            ["dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
            + ["--scheduler-file", str(file)],
        )
        deadline = time.monotonic() + 60
        while not file.exists() or not file.read_text().strip():
            self._check_alive()
            if time.monotonic() > deadline:
                raise TimeoutError("the Dask scheduler did not start within 60 s")
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written whole, but give it a moment
        self.address = json.loads(file.read_text())["address"]
        worker = ["dask", "worker", self.address, "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"]
        worker += ["--local-directory", str(where / "workers")]
        worker += ["--nworkers", str(nworkers)] if nanny else ["--no-nanny"]
        self._start("worker", worker)

    def _start(self, name, args):
        log = open(self.where / f"{name}.log", "w")
        self.logs.append(log)
        self.procs.append(
            subprocess.Popen(
                [str(self.python), "-m", *args],
                cwd=self.where,
                env=self.env,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,  # its own process group, stopped whole at the end
            )
        )

    def _check_alive(self):
        for p in self.procs:
            if p.poll() is not None:
                raise RuntimeError(f"{p.args} exited with {p.returncode}: {self.log_text()}")

    def log_text(self) -> str:
        return "\n".join((self.where / f"{n}.log").read_text()[-3000:] for n in ("scheduler", "worker"))

    def client(self, workers: int | None = None, timeout: float = 60):
        from distributed import Client

        client = Client(self.address, timeout=timeout)
        client.wait_for_workers(self.nworkers if workers is None else workers, timeout=timeout)
        return client

    def stop(self):
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(self.procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
        for log in self.logs:
            log.close()


def qcar(*args, cwd: Path, timeout: float = 180, **popen) -> subprocess.CompletedProcess:
    """The qcar command of this checkout (the client side), run from `cwd`."""
    return subprocess.run(
        qcar_command(*args), cwd=cwd, env=client_env(), capture_output=True, text=True, timeout=timeout, **popen
    )


def qcar_command(*args) -> list[str]:
    return [sys.executable, "-m", "qcar", *map(str, args)]


def client_env() -> dict:
    """The client runs this checkout's package (the venv's editable install may point at another)."""
    return clean_env(PYTHONPATH=str(ROOT / "scripts"))
