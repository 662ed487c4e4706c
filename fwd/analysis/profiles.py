"""Per-user profiles: the calibrated finger length that analysis and motion use.

One JSON file per user under ``$XDG_CONFIG_HOME/fwd/profiles/<user>.json`` (default
``~/.config/fwd/profiles``), or a folder given explicitly.
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fwd.errors import ConfigError

PROFILE_VERSION = 1
USER_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class Profile:
    user: str
    finger_mm: float
    method: str  # "touch", "image" or "manual"
    details: dict[str, Any] = field(default_factory=dict)
    updated: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"fwd_profile": PROFILE_VERSION, "user": self.user, "finger_mm": round(self.finger_mm, 2),
                "method": self.method, "details": self.details, "updated": self.updated}


def profile_dir(override: str | Path | None = None) -> Path:
    if override is not None:
        return Path(override)
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "fwd" / "profiles"


def profile_path(user: str, directory: str | Path | None = None) -> Path:
    if not USER_NAME.match(user):
        raise ConfigError(f"user name {user!r} must be letters, digits, '.', '_' or '-' (at most 64)")
    return profile_dir(directory) / f"{user}.json"


def save_profile(profile: Profile, directory: str | Path | None = None) -> Path:
    path = profile_path(profile.user, directory)
    stamped = Profile(profile.user, profile.finger_mm, profile.method, profile.details,
                      profile.updated or time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    temporary = path.with_suffix(".json.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary.write_text(json.dumps(stamped.to_json(), indent=1) + "\n", encoding="utf-8")
        temporary.replace(path)  # atomic: a reader never sees half a profile
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write profile ({exc.strerror})") from None
    return path


def load_profile(user: str, directory: str | Path | None = None) -> Profile:
    path = profile_path(user, directory)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no profile for user {user!r} (run fwd calibrate --user {user})") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: unreadable profile ({exc})") from None
    version = data.get("fwd_profile") if isinstance(data, dict) else None
    if not isinstance(version, int) or version > PROFILE_VERSION:
        raise ConfigError(f"{path}: unsupported profile version {version!r}")
    finger = data.get("finger_mm")
    if not isinstance(finger, (int, float)) or not math.isfinite(finger) or finger <= 0:
        raise ConfigError(f"{path}: finger_mm must be a positive number, got {finger!r}")
    return Profile(str(data.get("user", user)), float(finger), str(data.get("method", "manual")),
                   dict(data.get("details") or {}), str(data.get("updated", "")))


def load_finger_mm(user: str, directory: str | Path | None = None) -> float:
    """The calibrated finger length of ``user`` (mm); ConfigError when there is none."""
    return load_profile(user, directory).finger_mm
