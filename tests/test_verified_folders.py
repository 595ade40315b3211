"""No generated folder is trusted that was not verified, and a generation never leaves a
half-written one that is (issue 27, items 1-2).

The manifest records the SHA-256 of every emitted file it vouches for (the compiled C and the
CMakeLists.txt); every reader — the bindings, ``check --generated``, ``simulate --generated``,
the CMake configure — refuses a folder whose files differ, naming the file. ``write_output``
replaces the manifest by a marker before it changes anything, writes each file through a
temporary file and ``os.replace``, and puts the new manifest back last: a generation that fails
part-way (here: the disk full at the third file) leaves no manifest, so nothing reads the mix.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import subprocess

import pytest

from generator.codegen import binding
from generator.codegen import output as codegen_output
from generator.codegen.emit import generate
from generator.codegen.output import PARTIAL, OutputError
from generator.codegen.provenance import GeneratedFolderError, check_folder
from generator.description.system import load_system
from generator.model.symbolic_system import SystemModelOptions

from helpers import GENERATED, multiarm, needs_cmake

SYSTEM = "dual_puma560_rod"
SOURCE = f"{SYSTEM}.c"


def _copy(tmp_path):
    folder = tmp_path / SYSTEM
    shutil.copytree(GENERATED / SYSTEM, folder)
    return folder


def test_the_committed_manifest_holds_the_digests_of_its_files():
    folder = GENERATED / SYSTEM
    digests = json.loads((folder / "manifest.json").read_text("utf-8"))["sha256"]
    assert set(digests) == {f"{SYSTEM}.h", SOURCE, "CMakeLists.txt"}
    for name, want in digests.items():
        assert hashlib.sha256((folder / name).read_bytes()).hexdigest() == want, name


def _edit(folder, how: str) -> None:
    path = folder / SOURCE
    text = path.read_text("utf-8")
    if how == "constant":  # one link length, 0.4318 -> 0.5318 m (the PUMA's a_2)
        assert "4.3180000000000002e-01" in text
        path.write_text(text.replace("4.3180000000000002e-01", "5.3180000000000002e-01", 1))
    elif how == "truncated":
        path.write_text(text[: len(text) // 2])
    else:
        path.unlink()


@pytest.mark.parametrize("how", ["constant", "truncated", "missing"])
def test_an_edited_file_is_refused_by_every_reader(tmp_path, how):
    folder = _copy(tmp_path)
    binding.read_manifest(folder)  # the copy itself is fine
    _edit(folder, how)
    with pytest.raises(binding.FolderIntegrityError, match=SOURCE):
        binding.read_manifest(folder)
    with pytest.raises(GeneratedFolderError, match=SOURCE):
        check_folder(load_system(SYSTEM), folder)
    for command in (["check", SYSTEM], ["simulate", "press", "--duration", "0.014", "-q"]):
        proc = multiarm([*command, "--generated", str(folder)], tmp_path, timeout=600)
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        assert proc.returncode == 2, proc.stdout[-1000:] + proc.stderr[-1000:]
        assert len(lines) == 1 and SOURCE in lines[0] and "Traceback" not in proc.stderr, lines


def test_a_manifest_without_digests_is_refused(tmp_path):
    folder = _copy(tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text("utf-8"))
    del manifest["sha256"]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(binding.FolderIntegrityError, match="lists no file digests"):
        binding.read_manifest(folder)


@needs_cmake
def test_cmake_configure_refuses_an_edited_source(tmp_path):
    folder = _copy(tmp_path)
    ok = subprocess.run(
        ["cmake", "-S", str(folder), "-B", str(tmp_path / "ok")], capture_output=True, text=True
    )
    assert ok.returncode == 0, ok.stderr[-2000:]
    _edit(folder, "constant")
    bad = subprocess.run(
        ["cmake", "-S", str(folder), "-B", str(tmp_path / "bad")], capture_output=True, text=True
    )
    assert bad.returncode != 0
    assert f"{SOURCE} is not the file multiarm" in " ".join(bad.stderr.split()), bad.stderr[-2000:]


def test_a_generation_out_of_space_leaves_the_old_folder(tmp_path, monkeypatch):
    """Disk full while writing the third file (issue 27): every file is staged before any is
    renamed, so the old folder stays as it was, manifest and all, still verified; nothing
    staged is left behind."""
    out = tmp_path / "model"
    generate(SYSTEM, out)  # the folder as it was
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    smooth = SystemModelOptions(friction="smooth")  # another model: other C
    real, calls = codegen_output.staged, []

    def disk_full_at_the_third_file(path, data):
        calls.append(path.name)
        if len(calls) == 4:  # the marker, then two files, then ENOSPC
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, data)

    monkeypatch.setattr(codegen_output, "staged", disk_full_at_the_third_file)
    with pytest.raises(OutputError, match="No space left on device.*as it was"):
        generate(SYSTEM, out, options=smooth)
    monkeypatch.setattr(codegen_output, "staged", real)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    check_folder(load_system(SYSTEM), out)  # still the verified old model


def test_a_generation_killed_while_renaming_leaves_no_trusted_folder(tmp_path, monkeypatch):
    """Killed among the renames (the only window left): no manifest, so no reader trusts the
    folder, every file is whole (old or new), and a rerun writes there without --force."""
    out = tmp_path / "model"
    generate(SYSTEM, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    smooth = SystemModelOptions(friction="smooth")
    fresh = generate(SYSTEM, tmp_path / "fresh", options=smooth).files  # never generated/
    new = {name: text.encode() for name, text in fresh.items()}
    assert new[SOURCE] != before[SOURCE]
    real, calls = os.replace, []

    def killed_at_the_third_rename(src, dst):
        calls.append(dst)
        if len(calls) == 3:
            raise KeyboardInterrupt  # as a kill would stop it: no cleanup of the folder
        real(src, dst)

    monkeypatch.setattr(codegen_output.os, "replace", killed_at_the_third_rename)
    with pytest.raises(KeyboardInterrupt):
        generate(SYSTEM, out, options=smooth)
    monkeypatch.setattr(codegen_output.os, "replace", real)

    assert not (out / "manifest.json").exists() and (out / PARTIAL).exists()
    for p in out.iterdir():  # every file is whole: the old one or the new one
        if p.name != PARTIAL and not p.name.endswith(".tmp"):  # staged, not yet renamed
            assert p.read_bytes() in (before.get(p.name), new.get(p.name)), p.name
    with pytest.raises(GeneratedFolderError, match="no manifest.json"):
        check_folder(load_system(SYSTEM), out)

    generate(SYSTEM, out, options=smooth)  # the marker says it is ours: no --force needed
    assert not (out / PARTIAL).exists()
    assert not [p for p in out.rglob("*.tmp")]  # what the kill left staged is gone
    assert binding.read_manifest(out)["model_options"]["friction"] == "smooth"


def test_an_edited_example_is_kept_and_the_new_one_written_beside_it(tmp_path, capsys):
    """``generate --runtime`` over a folder whose example/main.c the user edited keeps their
    file and writes the new one as example/main.c.new; an unedited example is replaced."""
    out = tmp_path / "app"
    generate(SYSTEM, out, runtime=True)
    example = out / "example" / "main.c"
    generated = example.read_text("utf-8")
    generate(SYSTEM, out, runtime=True)  # unedited: replaced in place, nothing beside it
    assert example.read_text("utf-8") == generated and not example.with_name("main.c.new").exists()
    example.write_text(generated + "/* my changes */\n", encoding="utf-8")
    generate(SYSTEM, out, runtime=True)
    assert example.read_text("utf-8").endswith("/* my changes */\n")
    assert example.with_name("main.c.new").read_text("utf-8") == generated
    assert "kept your edited" in capsys.readouterr().err
    binding.read_manifest(out)  # the folder is still whole and verified


def test_check_of_a_folder_uses_its_model_options(tmp_path, capsys):
    """``check --generated`` of a --no-rotors folder compares it with a reference without
    rotors (issue 27: it FAILed on D at 5e-1 against the default reference)."""
    from generator.cli import main

    out = tmp_path / "bare"
    generate(SYSTEM, out, options=SystemModelOptions(rotors=False))
    assert main(["check", SYSTEM, "--samples", "2", "--generated", str(out)]) == 0
    assert "FAIL" not in capsys.readouterr().out


def test_a_corrupt_manifest_is_named(tmp_path, capsys):
    """A manifest.json that is not JSON: one line naming it (was the bare JSON error)."""
    from generator.cli import main

    out = tmp_path / "model"
    shutil.copytree(GENERATED / SYSTEM, out)
    (out / "manifest.json").write_text("{", encoding="utf-8")
    assert main(["check", SYSTEM, "--samples", "1", "--generated", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{out / 'manifest.json'} is not valid JSON" in err[0], err
