"""systemd/: the unit verifies cleanly and is hardened; the udev rule and sysusers file."""

from __future__ import annotations

import fnmatch
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SYSTEMD = ROOT / "systemd"
ANALYZE = shutil.which("systemd-analyze")
needs_analyze = pytest.mark.skipif(
    ANALYZE is None, reason="systemd-analyze not installed (apt-get install systemd)"
)


@pytest.fixture
def unit(tmp_path: Path) -> Path:
    """fwd.service with ExecStart pointing at this interpreter (verify checks it exists)."""
    text = (SYSTEMD / "fwd.service").read_text()
    assert "ExecStart=/usr/bin/fwd run\n" in text
    path = tmp_path / "fwd.service"
    path.write_text(text.replace("ExecStart=/usr/bin/fwd run", f"ExecStart={sys.executable} -m fwd run"))
    return path


@needs_analyze
def test_verify_has_empty_stderr(unit: Path) -> None:
    result = subprocess.run(
        [ANALYZE, "verify", str(unit)], capture_output=True, text=True, timeout=60, cwd=unit.parent
    )
    assert result.stderr == ""
    assert result.returncode == 0


@needs_analyze
def test_security_exposure_is_low(unit: Path) -> None:
    result = subprocess.run(
        [ANALYZE, "security", "--offline=yes", str(unit)], capture_output=True, text=True, timeout=60
    )
    match = re.search(r"Overall exposure level for fwd\.service: (\d+\.\d+)", result.stdout)
    assert match, result.stdout + result.stderr
    assert float(match.group(1)) <= 2.5


def unit_options() -> dict[str, list[str]]:
    options: dict[str, list[str]] = {}
    for line in (SYSTEMD / "fwd.service").read_text().splitlines():
        if "=" in line and not line.startswith(("#", "[")):
            key, _, value = line.partition("=")
            options.setdefault(key, []).append(value)
    return options


def test_unit_has_the_service_contract() -> None:
    options = unit_options()
    assert options["Type"] == ["notify"]
    assert options["Restart"] == ["on-failure"]
    assert options["DynamicUser"] == ["yes"]
    assert options["DeviceAllow"] == ["char-hidraw rw"]
    assert options["SupplementaryGroups"] == ["fwd"]
    assert options["ConfigurationDirectory"] == ["fwd"]
    assert options["StateDirectory"] == ["fwd"]
    assert re.fullmatch(r"\d+s", options["WatchdogSec"][0])
    assert options["ExecReload"] == ["/bin/kill -HUP $MAINPID"]


def test_unit_bounds_memory_and_tasks() -> None:
    options = unit_options()
    mib = {key: int(re.fullmatch(r"(\d+)M", options[key][0]).group(1)) for key in ("MemoryHigh", "MemoryMax")}
    assert 256 <= mib["MemoryHigh"] < mib["MemoryMax"] <= 1024  # room for the scientific stack, not for a leak
    assert 32 <= int(options["TasksMax"][0]) <= 256
    assert "OPENBLAS_NUM_THREADS=1" in options["Environment"][0].split()  # else BLAS starts a thread per core


RULE = re.compile(
    r'SUBSYSTEM=="hidraw", KERNELS=="\*:([0-9A-F]{4}):([0-9A-F]{4})\.\*", GROUP="fwd", MODE="0660"'
)


def test_udev_rules_grant_the_group_by_vendor_and_product() -> None:
    lines = [
        line for line in (SYSTEMD / "70-fwd.rules").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    assert lines
    for line in lines:
        assert RULE.fullmatch(line), line
    # the kernel names hid devices BUS:VID:PID.N in upper-case hex, e.g. a 3M overlay on USB
    kernel_name = "0003:0596:0500.0007"
    globs = [re.search(r'KERNELS=="([^"]+)"', line).group(1) for line in lines]  # type: ignore[union-attr]
    assert [fnmatch.fnmatchcase(kernel_name, glob) for glob in globs].count(True) == 1
    assert not any(fnmatch.fnmatchcase("0003:0596:0501.0007", glob) for glob in globs)


@pytest.mark.skipif(shutil.which("systemd-sysusers") is None, reason="systemd-sysusers not installed")
def test_sysusers_creates_the_group(tmp_path: Path) -> None:
    (tmp_path / "etc").mkdir()
    subprocess.run(
        ["systemd-sysusers", f"--root={tmp_path}", str(SYSTEMD / "fwd.sysusers")],
        check=True, capture_output=True, timeout=60,
    )
    assert re.search(r"^fwd:x:\d+:", (tmp_path / "etc" / "group").read_text(), re.M)
