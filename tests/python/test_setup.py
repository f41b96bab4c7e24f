"""scripts/setup.sh decides by what bindgen will actually load (issue 11): a stock Debian machine
has libclang-cpp14 but no libclang, and the old glob `libclang*.so*` mistook one for the other.

The detection (scripts/find_libclang.sh) runs against fake directory trees here; setup.sh itself
runs with a fake `apt-get` first on PATH that records what it was asked to install.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIND = ROOT / "scripts" / "find_libclang.sh"


def tree(tmp_path: Path, *files: str) -> Path:
    for f in files:
        p = tmp_path / f.lstrip("/")
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"\x7fELF")
    return tmp_path


def find(root: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "LIBCLANG_PATH"}
    return subprocess.run(
        ["bash", str(FIND), str(root)], check=False, capture_output=True, text=True, env=env, timeout=30
    )


# A stock Debian 12 machine: LLVM 14's C++ interface and LLVM itself, but not libclang.
STOCK = (
    "/usr/lib/llvm-14/lib/libclang-cpp.so.14",
    "/usr/lib/x86_64-linux-gnu/libclang-cpp.so.14",
    "/usr/lib/llvm-14/lib/libLLVM-14.so.1",
)


def test_libclang_cpp_alone_is_not_libclang(tmp_path):
    assert find(tree(tmp_path, *STOCK)).returncode == 1


@pytest.mark.parametrize(
    "library",
    [
        "/usr/lib/llvm-14/lib/libclang.so",  # libclang-14-dev's link
        "/usr/lib/llvm-14/lib/libclang-14.so.1",  # libclang1-14, Debian's runtime package
        "/usr/lib/x86_64-linux-gnu/libclang-14.so.14.0.6",
        "/usr/lib/x86_64-linux-gnu/libclang.so.1",
        "/usr/local/lib/libclang-17.so",
    ],
)
def test_a_libclang_bindgen_loads_is_found(tmp_path, library):
    proc = find(tree(tmp_path, *STOCK, library))
    assert proc.returncode == 0
    assert proc.stdout.strip() == str(tmp_path) + library


def test_libclang_path_wins(tmp_path):
    custom = tree(tmp_path / "custom", "lib/libclang.so")
    env = {**os.environ, "LIBCLANG_PATH": str(custom / "lib")}
    proc = subprocess.run(
        ["bash", str(FIND), str(tree(tmp_path / "sys", *STOCK))], check=False, capture_output=True, text=True, env=env
    )
    assert proc.stdout.strip() == str(custom / "lib" / "libclang.so")


def fake_apt(tmp_path: Path, sysroot: Path) -> tuple[Path, Path]:
    """A fake apt-get that logs its arguments and, for libclang-dev, drops a libclang into the
    fake tree as the real package would."""
    bindir = tmp_path / "bin"
    bindir.mkdir()
    log = tmp_path / "apt.log"
    script = bindir / "apt-get"
    script.write_text(
        "#!/usr/bin/env bash\n"
        f'echo "$@" >> "{log}"\n'
        'if [[ " $* " == *" libclang-dev "* ]]; then\n'
        f'  mkdir -p "{sysroot}/usr/lib/llvm-14/lib" && touch "{sysroot}/usr/lib/llvm-14/lib/libclang-14.so.1"\n'
        "fi\n"
    )
    script.chmod(0o755)
    return bindir, log


def setup_env(bindir: Path, sysroot: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "LIBCLANG_PATH"}
    env.update(PATH=f"{bindir}:{env['PATH']}", QCAR_SYSROOT=str(sysroot))
    return env


def run_setup(tmp_path: Path, *files: str) -> tuple[subprocess.CompletedProcess, Path, Path]:
    """setup.sh on a fake tree holding `files`, with the fake apt-get: (process, log, tree)."""
    sysroot = tree(tmp_path / "root", *files)
    bindir, log = fake_apt(tmp_path, sysroot)
    proc = subprocess.run(
        ["bash", str(ROOT / "scripts" / "setup.sh")],
        check=False,
        capture_output=True,
        text=True,
        env=setup_env(bindir, sysroot),
        timeout=300,
    )
    return proc, log, sysroot


@pytest.mark.skipif(os.geteuid() != 0, reason="setup.sh installs with apt-get as root (sudo otherwise)")
def test_setup_installs_libclang_dev_on_a_stock_machine(tmp_path):
    proc, log, sysroot = run_setup(tmp_path, *STOCK)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "installing libclang-dev" in proc.stdout
    assert "libclang-dev" in log.read_text()
    assert "libclang installed: " + str(sysroot) in proc.stdout


@pytest.mark.skipif(os.geteuid() != 0, reason="setup.sh installs with apt-get as root (sudo otherwise)")
def test_setup_leaves_a_machine_with_libclang_alone(tmp_path):
    proc, log, _ = run_setup(tmp_path, *STOCK, "/usr/lib/llvm-14/lib/libclang-14.so.1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert not log.exists() or "libclang" not in log.read_text()
