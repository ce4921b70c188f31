"""The scripts in examples/ run as documented, each within a small time budget."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import uuid
from pathlib import Path

from procs import free_port

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
BUDGET_S = 20.0


def run_example(name: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=BUDGET_S)


def test_every_example_is_tested_and_documented():
    names = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    assert names == ["01_mpc_step.py", "02_pair_loop_sim.py", "03_zenoh_peer.py"]
    for name in names:
        text = (EXAMPLES / name).read_text()
        assert text.startswith('"""' + name[:2] + " — "), name     # numbered and titled
        assert f"examples/{name}" in text, f"{name}'s docstring says how to run it"


def test_01_mpc_step():
    r = run_example("01_mpc_step.py")
    assert r.returncode == 0, r.stderr
    assert "status 'closed-form'" in r.stdout
    assert "status 'solved'" in r.stdout            # the eq. 20 bound binds: DAQP solves


def test_02_pair_loop_sim(tmp_path):
    plot = tmp_path / "slip.png"
    r = run_example("02_pair_loop_sim.py", "--seconds", "4", "--plot", str(plot))
    assert r.returncode == 0, r.stderr
    assert "slip-recover over the 'sim' plant: 240 ticks" in r.stdout, r.stdout
    assert plot.stat().st_size > 0


def test_03_zenoh_peer_without_a_server_says_so():
    pair = "x" + uuid.uuid4().hex[:8]         # nobody's pair, on a port nobody listens on
    r = run_example("03_zenoh_peer.py", "--pair", pair,
                    "--connect", f"tcp/127.0.0.1:{free_port()}", "--timeout", "1")
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert f"no tandem serve answered on tandem/{pair}/server/status" in r.stderr
    assert "sent Goal" not in r.stdout


# --- the documentation the examples belong to: README.md, CHANGELOG.md and docs/ ---------------

DOCS = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]


def _slug(heading: str) -> str:
    """GitHub's anchor for a Markdown heading."""
    return re.sub(r"[^\w\- ]", "", heading.replace("`", "").strip().lower()).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    return {_slug(m) for m in re.findall(r"^#+\s+(.*)$", text, flags=re.M)}


def test_docs_relative_links_resolve():
    bad = []
    for doc in DOCS:
        text = re.sub(r"```.*?```", "", doc.read_text(), flags=re.S)
        for link in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"^[a-z]+://", link):
                continue
            path, _, frag = link.partition("#")
            target = (doc.parent / path).resolve() if path else doc
            if not target.exists() or (frag and frag not in _anchors(target)):
                bad.append(f"{doc.relative_to(ROOT)}: {link}")
    assert not bad, bad


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def test_docs_commands_name_real_subcommands_and_flags():
    """Every `tandem …` command the docs show (code blocks and inline) names a subcommand that
    exists and only flags that subcommand takes."""
    from server.app.cli import build_parser
    parser = build_parser()
    bad, seen = [], 0
    for doc in DOCS[:1] + DOCS[2:]:                 # the CHANGELOG quotes history
        text = doc.read_text()
        lines = [ln for blk in re.findall(r"```[a-z]*\n(.*?)```", text, flags=re.S)
                 for ln in blk.split("\n") if not ln.lstrip().startswith("#")]
        lines += re.findall(r"`([^`\n]*tandem [^`\n]*)`", re.sub(r"```.*?```", "", text, flags=re.S))
        for line in lines:
            m = re.search(r"(?:^|\s|/)tandem\s+(.*)", line.split(" # ")[0])
            if not m or re.match(r"[\w-]+:", m.group(1)):      # none, or a program's output line
                continue
            words, p, path = m.group(1).split(), parser, []
            while words and words[0] in _subparsers(p):
                p = _subparsers(p)[words[0]]
                path.append(words.pop(0))
            seen += 1
            opts = {o for a in p._actions for o in a.option_strings}
            flags = re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", " ".join(words))
            if not path or set(flags) - opts:
                bad.append(f"{doc.name}: {line.strip()}")
    assert seen > 50 and not bad, bad
