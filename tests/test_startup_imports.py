"""Commands start at once: building the parser, and the everyday commands, import no numeric stack.

What is imported is asserted, never how long it takes (bench/startup.py measures that).
Each case runs in a fresh interpreter, since this test process has imported everything.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

#: the stacks that made every command take seconds to start
HEAVY = ("numpy", "scipy", "sklearn", "matplotlib")
PROBE = """
import json, sys
from fwd.cli import build_parser, main
args = json.loads(sys.argv[1])
try:
    status = main(args) if args is not None else build_parser() and 0
except SystemExit as exc:
    status = exc.code
print(json.dumps({"status": status, "modules": sorted({m.split('.')[0] for m in sys.modules})}))
"""


def imported_by(argv: list[str] | None, cwd: Path) -> tuple[object, set[str]]:
    done = subprocess.run([sys.executable, "-c", PROBE, json.dumps(argv)], capture_output=True, text=True,
                          cwd=cwd, timeout=120, check=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    return result["status"], set(result["modules"])


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    recording = tmp_path / "tiny.fwdrec"
    recording.write_text('{"fwdrec": 1, "device": {"name": "t", "width_mm": 300, "height_mm": 200}}\n'
                         '{"t": 0.1, "contacts": [{"id": 1, "x": 10, "y": 10}]}\n{"t": 0.2, "contacts": []}\n')
    config = tmp_path / "fwd.toml"
    config.write_text(f'[[devices]]\nuri = "replay:{recording}"\n')
    (tmp_path / "root").mkdir()
    return {"recording": recording, "config": config, "root": tmp_path / "root"}


def test_building_the_parser_imports_no_numeric_stack(tmp_path: Path) -> None:
    status, modules = imported_by(None, tmp_path)
    assert status == 0
    assert modules.isdisjoint(HEAVY), sorted(modules & set(HEAVY))


@pytest.mark.parametrize("command", ["help", "contacts", "describe", "devices", "check-config", "listen"])
def test_everyday_commands_import_no_numeric_stack(command: str, files: dict[str, Path], tmp_path: Path) -> None:
    argv = {
        "help": ["--help"],
        "contacts": ["contacts", str(files["recording"])],
        "describe": ["describe", "05 0d 09 04 a1 01 09 22 a1 02 09 42 15 00 25 01 75 01 95 01 81 02 c0 c0"],
        "devices": ["devices", "--root", str(files["root"])],
        "check-config": ["check-config", "--config", str(files["config"])],
        # no publisher there: it gives up at once, having imported all it needs to listen
        "listen": ["listen", "tcp://127.0.0.1:1", "--connect-timeout", "0.01"],
    }[command]
    status, modules = imported_by(argv, tmp_path)
    assert status == (1 if command == "listen" else 0)
    assert modules.isdisjoint(HEAVY), sorted(modules & set(HEAVY))


def test_commands_that_need_the_stacks_still_get_them(files: dict[str, Path], tmp_path: Path) -> None:
    # the lazy imports are real imports: analyze imports what the analysis needs when it runs
    status, modules = imported_by(["analyze", "sim:?type=walk&count=1&seed=1", "--json"], tmp_path)
    assert status == 0 and {"numpy", "sklearn"} <= modules


def test_lazy_choices_still_check_and_list_the_names(capsys) -> None:
    from fwd.analysis.path import METHODS
    from fwd.cli import main

    with pytest.raises(SystemExit) as stopped:
        main(["path", "steps.json", "--method", "nope"])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert all(repr(name) in err for name in METHODS), err
    with pytest.raises(SystemExit):
        main(["path", "--help"])
    assert ", ".join(METHODS[:2]) in capsys.readouterr().out.replace("\n", " ").replace("  ", " ")


def test_progress_redraws_only_on_a_terminal() -> None:
    import io

    from fwd.cli._common import progress_line

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    assert progress_line("reading ", io.StringIO()) is None  # a pipe or a file keeps no \r redraws
    screen = Terminal()
    show = progress_line("reading ", screen)
    assert show is not None
    show(1, 2, "a.fwdrec")
    show(2, 2, "b.fwdrec")
    assert screen.getvalue().startswith("\rreading 1/2 a.fwdrec") and screen.getvalue().endswith("\n")
    assert screen.getvalue().count("\r") == 2


@pytest.mark.parametrize("command", ["diag", "check-config", "replay"])
def test_every_command_help_has_examples(command: str, capsys) -> None:
    from fwd.cli import main

    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    examples = out[out.index("examples:"):].splitlines()[1:]
    assert examples and all(line.startswith("  fwd ") for line in examples if line.strip())
