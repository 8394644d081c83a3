"""Shared helpers for the peer tests (pytest, real MAVLink peers: pymavlink, MAVProxy).

scripts/checks/40-peers.sh builds the Rust side and exports its paths; a test that needs a path
that is not exported fails (it does not skip), so a broken build cannot pass as "no tests".
"""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DIALECT_XML = REPO / "mav-dialect" / "message_definitions" / "propsonar.xml"


def env_path(name: str) -> Path:
    """An executable or file path exported by 40-peers.sh; fails the test when missing."""
    value = os.environ.get(name)
    if not value:
        pytest.fail(f"{name} is not set: run the peer tests through scripts/checks/40-peers.sh")
    path = Path(value)
    if not path.exists():
        pytest.fail(f"{name}={path} does not exist")
    return path


def run(cmd, *, input_bytes: bytes | None = None, timeout_s: float = 60.0) -> bytes:
    """Runs cmd, returns stdout; fails the test with stderr on a nonzero exit."""
    proc = subprocess.run(
        [str(c) for c in cmd], input=input_bytes, capture_output=True, timeout=timeout_s
    )
    if proc.returncode != 0:
        pytest.fail(
            f"{' '.join(map(str, cmd))} exited {proc.returncode}: "
            f"{proc.stderr.decode(errors='replace').strip()}"
        )
    return proc.stdout


def mavgen_python(xml: Path, out_dir: Path, module_name: str):
    """Generates pymavlink bindings (MAVLink 2, Python) for xml with mavgen and imports them."""
    from pymavlink.generator import mavgen

    out = out_dir / f"{module_name}.py"
    opts = mavgen.Opts(str(out), wire_protocol="2.0", language="Python3", validate=True)
    if not mavgen.mavgen(opts, [str(xml)]):
        pytest.fail(f"mavgen failed on {xml}")
    spec = importlib.util.spec_from_file_location(module_name, out)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def propsonar_mavlink(tmp_path_factory):
    """pymavlink bindings generated from the project's dialect XML (common.xml + propsonar)."""
    return mavgen_python(DIALECT_XML, tmp_path_factory.mktemp("mavgen"), "propsonar_mavlink")


@pytest.fixture(scope="session")
def propsonar_bin() -> Path:
    """The `propsonar` binary (PROPSONAR_BIN, built by scripts/checks/40-peers.sh)."""
    return env_path("PROPSONAR_BIN")
