"""The documentation: the site builds without a warning, the README stays a short product page
whose first commands are the quick start with the main job and the test command, its links
resolve, and the command line's reference names every subcommand."""
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: The README's limit (bytes).
README_MAX_BYTES = 12 * 1024
QUICK_START = [
    "python3 -m venv .venv && .venv/bin/pip install . && .venv/bin/auv-cosim run fig4",
    ".venv/bin/auv-cosim reproduce",
]
TEST_COMMAND = ("(dpkg -s libtbb12 >/dev/null 2>&1 || (apt-get update -qq && apt-get install -y -qq libtbb12)) "
                "&& python3 -m venv .venv && .venv/bin/pip install '.[test]' && .venv/bin/pytest -q")
_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def shell_blocks(text: str) -> list[list[str]]:
    """The commands of each fenced shell block (``bash``, ``sh``, ``shell``), comments and blank
    lines left out."""
    return [[line.strip() for line in body.splitlines() if line.strip() and not line.lstrip().startswith("#")]
            for lang, body in _FENCE.findall(text) if lang in ("bash", "sh", "shell")]


def test_the_site_builds_strictly_without_a_warning(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file",
                           str(ROOT / "mkdocs.yml"), "--site-dir", str(tmp_path / "site")],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, output
    assert "WARNING" not in output, output
    assert (tmp_path / "site" / "index.html").is_file()
    assert (tmp_path / "site" / "guide" / "own-controller" / "index.html").is_file()
    assert (tmp_path / "site" / "examples" / "own_controller" / "own_pd.py").is_file()


def test_the_readme_is_short_and_opens_with_the_quick_start_and_the_test_command():
    data = README.read_bytes()
    assert len(data) <= README_MAX_BYTES, f"README.md has {len(data)} bytes, more than {README_MAX_BYTES}"
    blocks = shell_blocks(data.decode())
    assert blocks[0] == QUICK_START
    assert blocks[1] == [TEST_COMMAND]
    # CI runs the same tests the same way
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert TEST_COMMAND.endswith(ci)
    # and the guide gives the same commands
    install = shell_blocks((ROOT / "docs" / "guide" / "install.md").read_text())
    assert [QUICK_START[0]] in install and [QUICK_START[1]] in install and [TEST_COMMAND] in install


def test_the_readmes_links_resolve():
    text = README.read_text()
    targets = re.findall(r"\]\(([^)\s]+)\)", text)
    assert any(t.startswith("docs/") for t in targets)
    for target in targets:
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        assert (ROOT / target.split("#")[0]).exists(), target


def test_the_command_line_reference_names_every_subcommand():
    script = Path(sys.executable).with_name("auv-cosim")
    command = [str(script)] if script.is_file() else [sys.executable, "-m", "auv_cosim.cli"]
    proc = subprocess.run([*command, "--help"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    listing = proc.stdout.split("positional arguments:")[1].split("options:")[0]
    commands = re.findall(r"^ {4}([a-z][a-z-]+)", listing, re.MULTILINE)
    assert len(commands) >= 15 and "run" in commands and "reproduce" in commands
    reference = (ROOT / "docs" / "guide" / "cli.md").read_text()
    for name in commands:
        assert f"auv-cosim {name}" in reference, name
