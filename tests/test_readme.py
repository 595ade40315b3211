"""The README's code blocks run (issue 13, "docs that run"), and so does the generated README's C.

Every fenced block of README.md has a language, and each language has its check:

* ``python``: executed, all blocks in order in one namespace (later blocks use earlier imports),
  from a scratch folder;
* ``sh``: executed line by line with bash from a scratch copy of the files they name
  (``examples/``), ``.venv/bin/multiarm`` and ``multiarm`` being this checkout's
  ``python -m generator``; every line must exit 0;
* ``console``: long-running commands (``make demo``, a wheel build, the runtime's ctest) that
  other tests and CI run in full: each ``multiarm`` line must parse and each ``make`` target
  must exist in the Makefile;
* ``text``: the command-line synopsis: every subcommand and every ``--option`` it shows must
  exist in that subcommand's parser;
* ``c``: compiled and run against the committed generated folder;
* ``cmake``: configured and built in a project with a ``generate --runtime`` folder.

A block in any other language fails the test, so nothing is silently left unchecked.
"""

from __future__ import annotations

import argparse
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

from helpers import ROOT, STRICT_C, multiarm, needs, needs_cmake, run

FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
LANGUAGES = {"python", "sh", "console", "text", "c", "cmake"}
GENERATED = ROOT / "generated" / "dual_puma560_rod"


def blocks(path: Path) -> list[tuple[str, str]]:
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(path.read_text(encoding="utf-8"))]


README = blocks(ROOT / "README.md")


def _of(language: str) -> list[str]:
    return [code for lang, code in README if lang == language]


def _parser() -> argparse.ArgumentParser:
    """multiarm's own parser (built by generator.cli.main, captured before it parses)."""
    from generator import cli

    captured = {}
    real = argparse.ArgumentParser.parse_args

    def capture(self, args=None, namespace=None):
        captured["parser"] = self
        raise SystemExit(0)

    argparse.ArgumentParser.parse_args = capture
    try:
        with pytest.raises(SystemExit):
            cli.main([])
    finally:
        argparse.ArgumentParser.parse_args = real
    return captured["parser"]


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def _commands(code: str) -> list[list[str]]:
    """The command lines of a shell block (continuations joined, comments dropped)."""
    out = []
    for line in code.replace("\\\n", " ").splitlines():
        line = line.split(" #", 1)[0].strip()
        if line and not line.startswith("#"):
            out.append(shlex.split(line))
    return out


def test_every_block_has_a_checked_language():
    bad = [(lang, code.splitlines()[0] if code else "") for lang, code in README]
    bad = [b for b in bad if b[0] not in LANGUAGES]
    assert not bad, f"README blocks without a checked language: {bad}"
    assert len(_of("python")) >= 2 and len(_of("sh")) >= 2 and _of("c") and _of("text")


def test_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__readme__"}
    for code in _of("python"):
        exec(compile(code, "README.md", "exec"), namespace)


def _multiarm_argv(words: list[str]) -> list[str] | None:
    """The argv after ``multiarm`` when the line runs multiarm, else None."""
    first = words[0]
    if first in ("multiarm", ".venv/bin/multiarm") or first.endswith("/bin/multiarm"):
        return words[1:]
    if len(words) > 2 and words[1:3] == ["-m", "generator"]:
        return words[3:]
    return None


def test_sh_blocks_run(tmp_path):
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    for code in _of("sh"):
        for words in _commands(code):
            argv = _multiarm_argv(words)
            if argv is None and words[0] == "arm-none-eabi-gcc" and shutil.which(words[0]) is None:
                pytest.skip("arm-none-eabi-gcc not installed (CI installs it)")
            if argv is not None:
                proc = multiarm(argv, tmp_path)
            else:
                proc = subprocess.run(
                    words, cwd=tmp_path, capture_output=True, text=True, timeout=1800
                )
            out = proc.stdout + proc.stderr
            assert "Traceback" not in out, out
            if argv is not None and argv[0] == "simulate" and proc.returncode == 1:
                # simulate's documented status 1: it ran, and a target failed (issue 12's
                # open figures on the paper's system); the targets must say which
                assert re.search(r"^targets:\n(.*\n)*\s+FAIL ", proc.stdout, re.M), out
                continue
            assert proc.returncode == 0, (words, out[-2000:])


def test_console_blocks_parse():
    """Every command of a console block parses; a folder that an earlier ``generate -o DIR`` of
    the same block makes is taken as made (the committed generated folder stands in for it)."""
    parser = _parser()
    targets = set(re.findall(r"^([\w-]+):", (ROOT / "Makefile").read_text(), re.M))
    seen = 0
    for code in _of("console"):
        made = set()
        for words in _commands(code):
            argv = _multiarm_argv(words)
            if argv is not None:
                if "--generated" in argv and argv[argv.index("--generated") + 1] in made:
                    argv[argv.index("--generated") + 1] = str(
                        ROOT / "generated" / "dual_puma560_rod"
                    )
                try:
                    parser.parse_args(argv)
                except SystemExit as exc:  # --help exits 0 after printing; an error exits 2
                    assert exc.code == 0 and "--help" in argv, (words, exc.code)
                if argv[0] == "generate" and "-o" in argv:
                    made.add(argv[argv.index("-o") + 1])
                seen += 1
            elif words[0] == "make":
                assert set(words[1:]) <= targets, words
                seen += 1
    assert seen >= 3


def test_synopsis_matches_the_parser():
    subs = _subparsers(_parser())
    (synopsis,) = _of("text")
    shown = set()
    for line in synopsis.splitlines():
        words = line.split("#", 1)[0].split()
        if not words or words[0] != "multiarm":
            continue
        name = words[1]
        assert name in subs, f"the synopsis shows an unknown command {name!r}"
        shown.add(name)
        options = {o for a in subs[name]._actions for o in a.option_strings}
        for opt in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", " ".join(words[2:])):
            for o in opt.split("|"):
                assert o in options, f"multiarm {name}: no option {o}"
    missing = set(subs) - shown
    assert not missing, f"commands the synopsis does not show: {sorted(missing)}"


def _compile_and_run(source: str, folder: Path, tmp: Path) -> None:
    prefix = folder.name
    main = tmp / "main.c"
    main.write_text(source)
    exe = tmp / "main"
    cmd = [
        "gcc",
        *STRICT_C,
        f"-I{folder}",
        str(main),
        str(folder / f"{prefix}.c"),
        "-lm",
        "-o",
        str(exe),
    ]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    run([str(exe)])


@needs("gcc")
def test_c_block_compiles_and_runs(tmp_path):
    (code,) = _of("c")
    _compile_and_run(code, GENERATED, tmp_path)


@needs("gcc")
def test_generated_readme_c_compiles_and_runs(tmp_path):
    """The generated README's C snippets, one after the other, as the body of main."""
    snippets = [code for lang, code in blocks(GENERATED / "README.md") if lang == "c"]
    assert len(snippets) >= 2
    body = "\n".join(snippets).replace('#include "dual_puma560_rod.h"', "")
    source = f'#include "dual_puma560_rod.h"\nint main(void) {{\n{body}\nreturn 0;\n}}\n'
    _compile_and_run(source, GENERATED, tmp_path)


@needs_cmake
def test_cmake_block_configures_and_builds(tmp_path):
    (code,) = _of("cmake")
    folder = re.search(r"add_subdirectory\((\S+)\)", code).group(1)
    generated = multiarm(
        ["generate", "dual_puma560_rod", "--runtime", "-o", folder, "-q"], tmp_path
    )
    assert generated.returncode == 0, generated.stderr
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.21)\nproject(app C)\n"
        f"add_executable(app {folder}/example/main.c)\n{code}"
    )
    subprocess.run(
        ["cmake", "-S", str(tmp_path), "-B", str(tmp_path / "build")],
        check=True,
        capture_output=True,
    )
    subprocess.run(["cmake", "--build", str(tmp_path / "build")], check=True, capture_output=True)
    assert "tau[0] =" in run([str(tmp_path / "build" / "app")])
