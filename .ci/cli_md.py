"""Rewrites every help block of docs/cli.md from the binary's own `--help`
output: `python3 .ci/cli_md.py [PATH-TO-frenetshift]` (default: the CI build
in $CARGO_TARGET_DIR or /tmp/frenetshift-ci-target). The test
`cli_md_is_the_binary_help` (crates/cli/tests/docs.rs) fails when a block and
the binary disagree."""
import os
import pathlib
import re
import subprocess
import sys

root = pathlib.Path(__file__).resolve().parent.parent
target = os.environ.get("CARGO_TARGET_DIR", "/tmp/frenetshift-ci-target")
binary = sys.argv[1] if len(sys.argv) > 1 else f"{target}/debug/frenetshift"
page = root / "docs" / "cli.md"
text = page.read_text()


def block(m):
    args = m.group(1).split()
    out = subprocess.run([binary, *args, "--help"], capture_output=True, text=True, check=True).stdout
    return f"## `{m.group(1)}`\n\n```text\n{out.rstrip()}\n```"


new = re.sub(r"## `([^`]+)`\n\n```text\n.*?```", block, text, flags=re.S)
page.write_text(new)
print(f"{page}: {'rewritten' if new != text else 'unchanged'}")
