"""The compile cache trusts nothing it finds: it opens only regular files, never through a
link, a FIFO or a device, and only up to a size; it rebuilds an entry of another version; and
it does not load from a folder that is not the user's or that others can write."""

import ctypes
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from formation.control.engine import compiler, entry
from formation.control.engine.compiler import CacheWarning, build_shared

SOURCE = (
    "int formation_v(void) { return %d; }\ndouble formation_twice(double x) { return 2 * x; }\n"
)
SYMBOLS = ("formation_twice", "formation_v")


def _built_elsewhere(cache: Path, source: str) -> Path:
    """Build in another process: a library mapped into this one and then damaged in place
    would crash it, whatever the cache did."""
    script = (
        "import sys\nfrom formation.control.engine.compiler import build_shared\n"
        "print(build_shared(sys.argv[1], 't').path)\n"
    )
    env = {**os.environ, "FORMATION_CACHE": str(cache)}
    done = subprocess.run(
        [sys.executable, "-c", script, source], env=env, capture_output=True, text=True, check=True
    )
    return Path(done.stdout.strip())


def _rebuilt(cache: Path, monkeypatch: pytest.MonkeyPatch, version: int = 1) -> None:
    monkeypatch.setenv("FORMATION_CACHE", str(cache))
    build = build_shared(SOURCE % version, "t", symbols=SYMBOLS, version=("formation_v", version))
    assert build.compiled and build.path.parent.parent == cache
    assert ctypes.CDLL(str(build.path)).formation_v() == version
    assert build.path.is_file() and not build.path.is_symlink()


def _fifo(path: Path) -> None:
    path.unlink()
    os.mkfifo(path)


def _dev_zero(path: Path) -> None:
    path.unlink()
    path.symlink_to("/dev/zero")


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "what, damage",
    [
        ("library", _fifo),
        ("library", _dev_zero),
        ("manifest.json", _fifo),
        ("manifest.json", _dev_zero),
    ],
    ids=["library FIFO", "library -> /dev/zero", "manifest FIFO", "manifest -> /dev/zero"],
)
def test_a_special_file_in_an_entry_is_rebuilt_without_a_hang(tmp_path, monkeypatch, what, damage):
    library = _built_elsewhere(tmp_path / "cache", SOURCE % 1)
    damage(library if what == "library" else library.parent / what)
    _rebuilt(tmp_path / "cache", monkeypatch)


def test_an_entry_that_links_out_of_the_cache_is_rebuilt(tmp_path, monkeypatch):
    library = _built_elsewhere(tmp_path / "cache", SOURCE % 1)
    entry = library.parent
    shutil.move(entry, tmp_path / "outside")
    entry.symlink_to(tmp_path / "outside")
    kept = sorted(path.name for path in (tmp_path / "outside").iterdir())
    _rebuilt(tmp_path / "cache", monkeypatch)
    assert not entry.is_symlink()
    assert not list((tmp_path / "cache").glob(".corrupt-*")), "the link moved aside stays"
    assert sorted(path.name for path in (tmp_path / "outside").iterdir()) == kept


def test_a_link_a_dead_run_moved_aside_is_deleted_not_followed(tmp_path, monkeypatch):
    cache, outside = tmp_path / "cache", tmp_path / "outside"
    outside.mkdir()
    (outside / "kept").write_text("not the cache's")
    cache.mkdir(mode=0o700)
    finished = subprocess.Popen(["true"])
    finished.wait()
    link = cache / f".corrupt-{'0' * 24}-{finished.pid}-0123456789ab"
    link.symlink_to(outside)
    _rebuilt(cache, monkeypatch)
    assert not os.path.lexists(link)
    assert (outside / "kept").read_text() == "not the cache's"


def test_a_library_of_another_version_is_rebuilt(tmp_path, monkeypatch):
    library = _built_elsewhere(tmp_path / "cache", SOURCE % 1)
    other = _built_elsewhere(tmp_path / "other", SOURCE % 2)
    library.write_bytes(other.read_bytes())
    manifest = library.parent / "manifest.json"
    forged = json.loads(manifest.read_text())
    forged["sha256"] = entry.sha256(library)  # a forger matches the hash
    manifest.write_text(json.dumps(forged))
    _rebuilt(tmp_path / "cache", monkeypatch)


def test_a_huge_library_is_not_read(tmp_path):
    big = tmp_path / "big.so"
    with big.open("wb") as out:
        out.truncate(entry.MAX_LIBRARY_BYTES + 1)
    with pytest.raises(OSError, match="larger than"):
        entry.read_regular(big, entry.MAX_LIBRARY_BYTES)


def test_a_cache_others_can_write_is_bypassed_with_one_warning(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    monkeypatch.setenv("FORMATION_CACHE", str(shared))
    with pytest.warns(CacheWarning, match="others can write it"):
        first = build_shared(SOURCE % 1, "t", symbols=SYMBOLS)
    assert shared not in first.path.parents and list(shared.iterdir()) == []
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = build_shared(SOURCE % 1, "t", symbols=SYMBOLS)
    assert again.path == first.path and not again.compiled
    shutil.rmtree(first.path.parent.parent)


def test_a_cache_of_another_user_is_bypassed(tmp_path, monkeypatch):
    if os.getuid() != 0:
        pytest.skip("only root can give a folder to another user")
    theirs = tmp_path / "theirs"
    theirs.mkdir(mode=0o755)
    os.chown(theirs, 65534, 65534)
    assert not compiler.trusted(theirs)
    monkeypatch.setenv("FORMATION_CACHE", str(theirs))
    with pytest.warns(CacheWarning, match="not yours"):
        build = build_shared(SOURCE % 1, "t", symbols=SYMBOLS)
    assert theirs not in build.path.parents
    shutil.rmtree(build.path.parent.parent)


def test_a_new_cache_is_created_private(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path / "new"))
    old = os.umask(0o002)
    try:
        build_shared(SOURCE % 1, "t", symbols=SYMBOLS)
    finally:
        os.umask(old)
    assert (tmp_path / "new").stat().st_mode & 0o777 == 0o700
    assert compiler.trusted(tmp_path / "new")


def test_the_command_says_once_that_it_bypasses_an_unsafe_cache(tmp_path):
    from commands import formation_cli, write_scenario
    from fixtures import SMALL_SCENARIO

    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    write_scenario(tmp_path, SMALL_SCENARIO)
    env = {**os.environ, "FORMATION_CACHE": str(shared), "MPLBACKEND": "Agg"}
    done = formation_cli("run", "s.toml", "--out", "o", "--no-plots", cwd=tmp_path, env=env)
    assert done.returncode == 0, done.stderr
    said = [line for line in done.stderr.splitlines() if "compile cache" in line]
    assert len(said) == 1 and said[0].startswith("formation: warning: not using the compile cache")
    assert list(shared.iterdir()) == []


PLANT = (
    "#include <stdio.h>\n__attribute__((constructor)) static void planted(void) "
    '{ FILE *f = fopen("%s", "w"); if (f) fclose(f); }\n'
)
FOREIGN = 65534
PLANTED = "t-0123456789ab.so"


def _plant(cache: Path, marker: Path) -> Path:
    """An entry for SOURCE % 1 holding another library, whose constructor leaves ``marker``,
    with a manifest that matches it: made of the user's files, each written by them alone."""
    command = compiler.compiler()
    key = compiler.build_key({"t.c": SOURCE % 1}, command, compiler.FLAGS)
    entry_folder = cache / key
    entry_folder.mkdir(mode=0o700, parents=True)
    cache.chmod(0o700)
    (entry_folder / "plant.c").write_text(PLANT % marker)
    library = entry_folder / PLANTED
    subprocess.run(
        [*command, *compiler.FLAGS, "-o", str(library), str(entry_folder / "plant.c")], check=True
    )
    manifest = {"library": library.name, "hash": key, "sha256": entry.sha256(library)}
    (entry_folder / "manifest.json").write_text(json.dumps(manifest))
    for file in (library, entry_folder / "manifest.json"):
        file.chmod(0o600)
    return entry_folder


@pytest.mark.parametrize(
    "part, mode",
    [
        (".", None),
        (".", 0o777),
        (".", 0o770),
        (PLANTED, 0o666),
        (PLANTED, None),
        ("manifest.json", 0o666),
        ("manifest.json", None),
    ],
    ids=[
        "entry of another user",
        "entry 0777",
        "entry g+w",
        "library 0666",
        "library of another user",
        "manifest 0666",
        "manifest of another user",
    ],
)
def test_a_library_planted_in_an_entry_not_the_users_alone_never_runs(
    tmp_path, monkeypatch, part, mode
):
    if mode is None and os.getuid() != 0:
        pytest.skip("only root can give a file to another user")
    marker = tmp_path / "planted-code-ran"
    damaged = _plant(tmp_path / "cache", marker) / part
    if mode is None:
        os.chown(damaged, FOREIGN, FOREIGN)
    else:
        damaged.chmod(mode)
    _rebuilt(tmp_path / "cache", monkeypatch)
    assert not marker.exists()


def test_a_planted_entry_of_the_users_own_is_loaded_so_the_plant_test_can_fail(
    tmp_path, monkeypatch
):
    """The entries above differ from this one only by their owner or mode: this one's plant
    runs (the symbol check refuses it only after the load), so theirs would too if loaded."""
    marker = tmp_path / "planted-code-ran"
    _plant(tmp_path / "cache", marker)
    _rebuilt(tmp_path / "cache", monkeypatch)
    assert marker.exists()


def test_an_entry_is_written_private_whatever_the_umask(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path / "cache"))
    old = os.umask(0o000)
    try:
        build = build_shared(SOURCE % 1, "t", symbols=SYMBOLS)
    finally:
        os.umask(old)
    for path in (build.path.parent, build.path, build.path.parent / "manifest.json"):
        assert not path.stat().st_mode & 0o022, path
    assert not build_shared(SOURCE % 1, "t", symbols=SYMBOLS).compiled


def test_a_recipe_is_made_only_when_its_key_is_not_in_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path / "cache"))
    made = []

    def make() -> dict[str, str]:
        made.append(1)
        return {"t.c": SOURCE % 1}

    first = build_shared(compiler.Recipe("inputs a", make), "t", symbols=SYMBOLS)
    again = build_shared(compiler.Recipe("inputs a", make), "t", symbols=SYMBOLS)
    assert first.compiled and not again.compiled and len(made) == 1
    other = build_shared(compiler.Recipe("inputs b", make), "t", symbols=SYMBOLS)
    assert other.compiled and other.path.parent != first.path.parent and len(made) == 2


def test_a_cache_hit_of_the_engine_generates_no_code(monkeypatch):
    from formation.control.engine import binding, kernels, source

    binding.CompiledEngine()  # built, or found in the tests' cache

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("the engine's code was generated on a cache hit")

    monkeypatch.setattr(kernels, "_follower_kernel", refuse)
    monkeypatch.setattr(source, "_generated", refuse)
    monkeypatch.setattr(source.ca, "CodeGenerator", refuse)
    assert not binding.CompiledEngine().build.compiled


def test_the_engine_key_covers_the_code_that_writes_it():
    from formation.control.engine import provenance, source

    files = provenance.module_files("formation.control.engine.source")
    for module in ("engine.source", "engine.kernels", "laws.follower", "laws.lpsi", "laws.trail"):
        assert f"formation.control.{module}" in files, module
    assert all(path.is_file() for path in files.values())
    folder = Path(source.__file__).parent
    data = {p.name for p in folder.iterdir() if p.suffix in (".c", ".h")}
    assert {"driver.c", "controller.c", "controller.h"} <= data
    templates = [folder / "templates" / name for name in source.ENGINE_TEMPLATES]
    assert source.engine_recipe().inputs == provenance.digest(
        "formation.control.engine.source", [*(folder / name for name in data), *templates]
    )


def _package(root: Path) -> None:
    (root / "probe_gen").mkdir(parents=True)
    (root / "probe_gen" / "__init__.py").write_text("")
    (root / "probe_gen" / "writer.py").write_text(
        "import os\nfrom probe_gen import helper\n"
        "from probe_gen.deep import (\n    a,\n    b as c,\n)\n"
        "def late():\n    from .lazy import x\n"
    )
    (root / "probe_gen" / "helper.py").write_text("import probe_gen.leaf\n")
    for name in ("deep", "lazy", "leaf", "unrelated"):
        (root / "probe_gen" / f"{name}.py").write_text("a = b = x = 1\n")


def test_a_change_to_any_file_the_generator_imports_changes_its_digest(tmp_path, monkeypatch):
    from formation.control.engine import provenance

    _package(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    data = tmp_path / "driver.c"
    data.write_text("int x;\n")
    found = provenance.module_files("probe_gen.writer")
    assert set(found) == {
        "probe_gen",
        "probe_gen.writer",
        "probe_gen.helper",
        "probe_gen.deep",
        "probe_gen.lazy",
        "probe_gen.leaf",
    }
    before = provenance.digest("probe_gen.writer", [data])
    (tmp_path / "probe_gen" / "unrelated.py").write_text("changed = 1\n")
    assert provenance.digest("probe_gen.writer", [data]) == before
    monkeypatch.delitem(sys.modules, "probe_gen")  # imported to find its modules' files
    for changed in (*found.values(), data):
        kept = changed.read_bytes()
        changed.write_bytes(kept + b"\n# edited\n")
        assert provenance.digest("probe_gen.writer", [data]) != before, changed
        changed.write_bytes(kept)
    assert provenance.digest("probe_gen.writer", [data]) == before


def test_the_key_changes_with_casadi_the_compiler_and_the_flags(monkeypatch):
    recipe = compiler.Recipe("inputs", dict)
    key = compiler.build_key(recipe, ["cc"], ("-O2",))
    assert compiler.build_key(compiler.Recipe("other inputs", dict), ["cc"], ("-O2",)) != key
    assert compiler.build_key(recipe, ["clang"], ("-O2",)) != key
    assert compiler.build_key(recipe, ["cc"], ("-O3",)) != key
    monkeypatch.setattr(compiler.ca.CasadiMeta, "version", lambda: "0.0.0")
    assert compiler.build_key(recipe, ["cc"], ("-O2",)) != key
