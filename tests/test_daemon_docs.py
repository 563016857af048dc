"""Every `motorik ...` command the config README shows parses with the real CLI (issue 17: it said
`daemon --config`, the flag is `--zenoh-config`)."""
import argparse
import importlib
import os
import re
import shlex

import pytest

from motorik.runtime.cli import COMMANDS

README = os.path.join(os.path.dirname(__file__), "..", "runtime", "config", "README.md")


def commands_in(path):
    text = open(path, encoding="utf-8").read()
    return [m.group(1) for m in re.finditer(r"`(motorik [^`]+)`", text)]


def parse(line):
    words = shlex.split(line.replace("<robot>", "panda"))[1:]
    module = importlib.import_module(f"motorik.runtime.cli.{COMMANDS[words[0]][0]}")
    p = argparse.ArgumentParser(prog=f"motorik {words[0]}", exit_on_error=False)
    module.add_arguments(p)
    return p.parse_args(words[1:])


def test_the_readme_shows_commands():
    found = commands_in(README)
    assert any(c.startswith("motorik daemon") for c in found) and any(c.startswith("motorik echo") for c in found)


@pytest.mark.parametrize("line", commands_in(README))
def test_every_command_in_the_config_readme_parses(line):
    try:
        args = parse(line)
    except (argparse.ArgumentError, SystemExit) as exc:  # unknown flags end in SystemExit(2)
        pytest.fail(f"README: {line!r} does not parse: {exc}")
    if line.startswith("motorik daemon"):
        assert args.zenoh_config == "robot.json5"
