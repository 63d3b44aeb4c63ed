"""Discoverability of the CLI: every command and subcommand answers --help / -h with exit 0 and
lists every option it accepts (checked against the option list its parser names when given an
unknown option), `teleskill --version` prints the package version, `teleskill dmp help`
exits 0, and unknown options or stray arguments are errors."""
import re
import tomllib

import pytest

from conftest import REPO, run_teleskill

# (command words, words placed before the options)
SUBCOMMANDS = [
    (["dynamics"], []),
    (["dmp", "fit"], []),
    (["dmp", "rollout"], []),
    (["dmp", "sequence"], []),
    (["control", "serve"], []),
    (["control", "sim"], []),
    (["metrics", "tlx"], ["FILE.csv"]),
    (["metrics", "filter"], []),
    (["metrics", "homography"], []),
    (["metrics", "contour"], []),
    (["metrics", "mask"], []),
    (["metrics", "ultrasound"], []),
    (["metrics", "thickness"], []),
    (["policy", "check"], []),
    (["policy", "infer"], []),
    (["policy", "demo"], []),
    (["policy", "run"], []),
    (["teleop"], []),
    (["lcm", "log-to-csv"], []),
    (["lcm", "doctor"], []),
]


def top_level_commands():
    """Command words named in `teleskill --help` (so a command added later is covered too)."""
    out = run_teleskill("--help").stdout
    words = set()
    for line in out.splitlines():
        m = re.match(r"\s+teleskill ([a-z][a-z-]*)", line)
        if m:
            words.add(m.group(1))
    return sorted(words)


def test_version_matches_cargo():
    version = tomllib.loads((REPO / "Cargo.toml").read_text())["workspace"]["package"]["version"]
    for flag in ("--version", "-V"):
        assert run_teleskill(flag).stdout.strip() == f"teleskill {version}"


@pytest.mark.parametrize("flag", ["--help", "-h", "help"])
def test_top_level_help(flag):
    out = run_teleskill(flag).stdout
    for words, _ in SUBCOMMANDS:
        if words != ["metrics", "filter"]:  # `metrics filter` is a helper of the peer tests
            pattern = rf"teleskill {words[0]}\b" + (rf".*\b{words[-1]}\b" if len(words) > 1 else "")
            assert re.search(pattern, out), words


def test_every_top_level_command_has_help():
    commands = top_level_commands()
    assert {"dynamics", "dmp", "control", "metrics", "bench"} <= set(commands), commands
    for cmd in commands:
        for flag in ("--help", "-h"):
            proc = run_teleskill(cmd, flag, check=False)
            assert proc.returncode == 0, (cmd, flag, proc.stderr)
            assert proc.stdout.strip(), (cmd, flag)


@pytest.mark.parametrize("words,before", SUBCOMMANDS, ids=[" ".join(w) for w, _ in SUBCOMMANDS])
def test_subcommand_help_lists_every_option(words, before):
    helps = [run_teleskill(*words, *before, flag, check=False) for flag in ("--help", "-h")]
    for proc in helps:
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout == helps[0].stdout
    # the parser's own list of accepted options, from the error for an unknown one
    bad = run_teleskill(*words, *before, "--no-such-option", "1", check=False)
    assert bad.returncode != 0
    m = re.search(r"unknown option --no-such-option \(accepted: ([^)]*)\)", bad.stderr)
    assert m, bad.stderr
    accepted = [a.strip() for a in m.group(1).split(",")]
    assert accepted
    for option in accepted:
        assert re.search(rf"(^|\s){re.escape(option)}(\s|$)", helps[0].stdout, re.M), (option, helps[0].stdout)


@pytest.mark.parametrize("argv", [
    ["dynamics", "stray"],
    ["dmp", "fit", "stray"],
    ["bench", "dynamics", "--fast"],
    ["control", "serve", "extra"],
    ["no-such-command"],
    ["dmp", "no-such"],
    ["metrics", "no-such"],
])
def test_stray_arguments_are_errors(argv):
    proc = run_teleskill(*argv, check=False)
    assert proc.returncode != 0
    assert proc.stderr.startswith("teleskill: "), proc.stderr
