"""Parameter files, the command line, and the output folder."""

import importlib.util
import json
import os

import jax
import numpy as np
import pytest

import diffhull as dh
from diffhull._cli import main


def _same(a, b):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    return len(la) == len(lb) and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb))


@pytest.mark.parametrize("preset", ["patrol_boat", "sailing_ship"])
def test_params_file_round_trips_exactly(preset):
    p = getattr(dh.presets, preset)()
    options = dh.DesignOptions(n_ctrl=10, closure=True, curves="fair", sections="flat")
    text = dh.params_toml(p, options)
    q, opts = dh.parse_params(text)
    assert _same(p, q)
    assert opts == options
    for name in ("displacement", "lcb", "centreline", "deck_angle"):
        assert name in text
    assert "[m^3]" in text and "[deg]" in text  # units in the key docs


def _patrol_text(**replace):
    text = dh.params_toml(dh.presets.patrol_boat())
    lines = text.splitlines()
    for key, value in replace.items():
        lines = [f"{key} = {value}" if line.startswith(f"{key} = ") else line for line in lines]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    "text, needles",
    [
        ("beam = 6.0\n" + _patrol_text(), ["unknown key 'beam'"]),
        ("\n".join(line for line in _patrol_text().splitlines() if not line.startswith("lcf ")),
         ["missing key 'lcf'"]),
        (_patrol_text(displacement='"46.6"'), ["displacement = '46.6'", "must be a number"]),
        (_patrol_text(awp="true"), ["awp = True", "must be a number"]),
        (_patrol_text(draught="nan"), ["draught = nan", "finite"]),
        (_patrol_text(lwl="inf"), ["lwl = inf", "finite"]),
        (_patrol_text(lcb="17.5"), ["lcb = 17.5", "0 < lcb < lwl = 16.7"]),
        (_patrol_text(sac_area_aft="-1.0"), ["sac_area_aft", "-1", ">= 0"]),
        (_patrol_text(wl_angle_fore="95.0"), ["wl_angle_fore", "95", "-90 < angle < 90"]),
        (_patrol_text(displacement="200.0"), ["displacement = 200", "allowed: displacement <"]),
        (_patrol_text() + "[options]\nn_ctrl = 2\n", ["options.n_ctrl=2", "allowed"]),
        (_patrol_text() + "[options]\nclosure = 1\n", ["options.closure = 1", "true or false"]),
        (_patrol_text() + "[options]\nspeed = 1\n", ["unknown key 'options.speed'"]),
        (_patrol_text().replace("[deck_angle]\nx = [", "[deck_angle]\nx = [0.5, "), ["deck_angle", "must be equal"]),
        ("displacement = = 3\n", ["not valid TOML"]),
    ],
)
def test_bad_parameter_files_are_rejected_by_name(text, needles):
    with pytest.raises(dh.ParameterError) as info:
        dh.parse_params(text, "f.toml")
    msg = str(info.value)
    for needle in needles:
        assert needle in msg, msg


def test_bad_file_gives_message_exit_code_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(_patrol_text(lcb="-3.0"))
    out = tmp_path / "out"
    assert main(["design", "--params", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "lcb = -3" in err and "0 < lcb < lwl" in err and "Traceback" not in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]  # no temporary folder left
    assert main(["design", "--params", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2
    assert "cannot read parameter file" in capsys.readouterr().err


def test_infeasible_design_exits_nonzero_with_the_reason(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text(_patrol_text(displacement="30.0"))  # in range, but the SAC has no ship-like root
    assert main(["design", "--params", str(f), "--out", str(tmp_path / "o"), "--no-closure"]) == 1
    err = capsys.readouterr().err
    assert "design failed" in err and "displacement=30" in err
    assert not (tmp_path / "o").exists()


def test_console_command_flushes_its_output_and_returns_the_exit_code(tmp_path):
    """The ``diffhull`` entry point ends the process with os._exit after `main`: all of
    stdout and stderr still arrive, and the exit code is main's."""
    import subprocess
    import sys

    run = [sys.executable, "-c", "import sys; sys.argv[0] = 'diffhull'; from diffhull._cli import console; console()"]
    ok = subprocess.run(run + ["params", "--preset", "sailing-ship"], capture_output=True, text=True, check=False)
    assert ok.returncode == 0, ok.stderr
    p, _ = dh.parse_params(ok.stdout)  # the whole file came through
    assert _same(p, dh.presets.sailing_ship())
    bad = subprocess.run(run + ["design", "--params", str(tmp_path / "missing.toml")],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "cannot read parameter file" in bad.stderr


def test_help_on_every_subcommand(capsys):
    for argv in (["--help"], ["design", "--help"], ["hydrostatics", "--help"], ["params", "--help"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 0
        assert "usage: diffhull" in capsys.readouterr().out


def test_params_command_prints_a_file_that_designs(tmp_path, capsys):
    assert main(["params", "--preset", "sailing-ship"]) == 0
    text = capsys.readouterr().out
    p, opts = dh.parse_params(text)
    assert _same(p, dh.presets.sailing_ship())
    assert opts.closure


def test_hydrostatics_command_json(tmp_path, capsys, patrol_hull):
    f = tmp_path / "p.toml"
    f.write_text(dh.params_toml(dh.presets.patrol_boat()))
    assert main(["hydrostatics", str(f), "--no-closure", "--draught", "0.8", "0.89", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["draught"] for r in rows] == [0.8, 0.89]
    want = dh.hydrostatics(patrol_hull, 0.8).as_dict()
    assert rows[0] == pytest.approx(want, rel=1e-12)
    assert main(["hydrostatics", "--preset", "patrol-boat", "--no-closure", "--draught", "-1"]) == 2
    assert "--draught -1" in capsys.readouterr().err


def test_design_command_writes_every_file(tmp_path, capsys, patrol_hull):
    out = tmp_path / "out"
    assert main(["design", "--out", str(out), "--no-closure", "--stl-resolution", "24", "80"]) == 0
    printed = capsys.readouterr().out
    names = {p.name for p in out.iterdir()}
    assert names == {"hull.igs", "hull.step", "hull.stl", "offsets.csv", "lines.png", "hull.png",
                     "report.json", "params.toml"}
    assert "on surface" in printed and "largest distance" in printed and "wrote 8 files" in printed
    rep = json.loads((out / "report.json").read_text())
    h = dh.hydrostatics(patrol_hull).as_dict()
    assert rep["hydrostatics"] == pytest.approx(h, rel=1e-12)
    assert rep["draught"] == 0.89 and rep["status"] == 0
    assert rep["fit"]["largest_m"] <= 0.002
    assert set(rep["versions"]) >= {"diffhull", "jax", "numpy", "python"}
    assert all(abs(v["residual"]) < 1e-10 for k, v in rep["curve_constraints"].items() if k != "note")
    p, _ = dh.load_params(out / "params.toml")
    assert _same(p, dh.presets.patrol_boat())
    for name in ("lines.png", "hull.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a second run into the same folder replaces the files, keeping others there
    (out / "notes.txt").write_text("mine")
    assert main(["design", "--out", str(out), "--no-closure", "--stl-resolution", "12", "40"]) == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_failing_writer_leaves_the_output_folder_untouched(tmp_path, patrol_hull, monkeypatch):
    import diffhull._plots

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(diffhull._plots, "plot_hull", boom)
    out = tmp_path / "out"
    with pytest.raises(RuntimeError, match="disk full"):
        dh.write_outputs(patrol_hull, dh.DesignOptions(), out, stl_resolution=(12, 40))
    assert list(tmp_path.iterdir()) == []
    if importlib.util.find_spec("OCP") is None:
        return
    from diffhull import _cli, _output

    step = _cli._StepProcess()  # the command line's: hull.step written beside the others
    worker = step.proc
    with pytest.raises(RuntimeError, match="disk full"):
        _output._write_outputs(patrol_hull, dh.DesignOptions(), out, hydro=None, title="", stl_resolution=(12, 40),
                               both_sides=True, step=step)  # fmt: skip
    assert worker.poll() is not None and list(tmp_path.iterdir()) == []  # stopped, nothing left
    step.close()


def _step_body(path):
    """The STEP file but for its time stamp and OpenCASCADE's per-process product counter."""
    import re

    text = re.sub(r"(STEP translator [\d.]+) \d+", r"\1", path.read_text())
    return [line for line in text.splitlines() if not line.startswith("FILE_NAME")]


def test_step_process_writes_what_write_step_writes_and_falls_back(tmp_path, patrol_hull, monkeypatch):
    """The command line's STEP process writes the file `write_step` writes (but for the
    time stamp); a process that died, or no OpenCASCADE, leaves it to this process."""
    pytest.importorskip("OCP")
    from diffhull import _cli

    surface = patrol_hull.surface
    dh.write_step(surface, tmp_path / "direct.step", both_sides=False)
    step = _cli._StepProcess()
    worker = step.proc
    assert worker is not None
    assert step(surface, tmp_path / "worker.step", False)()
    assert worker.returncode == 0  # written by the worker, not the fallback
    assert _step_body(tmp_path / "worker.step") == _step_body(tmp_path / "direct.step")
    step = _cli._StepProcess()
    step.proc.kill()
    assert step(surface, tmp_path / "fallback.step", False)()  # written in process
    assert _step_body(tmp_path / "fallback.step") == _step_body(tmp_path / "direct.step")
    step.close()
    monkeypatch.setattr("importlib.util.find_spec", lambda name, *a: None)
    monkeypatch.setattr("diffhull._cad.have_occ", lambda: False)
    step = _cli._StepProcess()
    assert step.proc is None and not step(surface, tmp_path / "none.step", False)()
    assert not (tmp_path / "none.step").exists()


def test_cli_uses_a_persistent_compilation_cache(tmp_path, monkeypatch):
    import jax

    from diffhull._cli import _compilation_cache

    before = jax.config.jax_compilation_cache_dir
    try:
        jax.config.update("jax_compilation_cache_dir", None)
        monkeypatch.setenv("DIFFHULL_CACHE_DIR", "off")
        _compilation_cache()
        assert jax.config.jax_compilation_cache_dir is None
        monkeypatch.setenv("DIFFHULL_CACHE_DIR", str(tmp_path / "cache"))
        _compilation_cache()
        assert jax.config.jax_compilation_cache_dir == str(tmp_path / "cache")
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


# --- exported programs (diffhull._programs): a repeated command deserialises instead of tracing


def _scaled(x, options):
    return {"y": x["a"] * options[0] + x["b"], "n": x["a"].sum() * options[1]}


def _count_exports(monkeypatch) -> dict:
    """Count the calls of `_programs._export` (each a trace and export) in ``["export"]``."""
    from diffhull import _programs

    calls = {"export": 0}
    export = _programs._export

    def counted(*args):
        calls["export"] += 1
        return export(*args)

    monkeypatch.setattr(_programs, "_export", counted)
    return calls


@pytest.fixture
def programs(tmp_path, monkeypatch):
    """An empty exported-program folder and an empty in-process table, and a count of
    how often `_programs` traced and exported."""
    from diffhull import _programs

    monkeypatch.setattr(_programs, "_COMPILED", {})
    calls = _count_exports(monkeypatch)
    folder = tmp_path / "programs"
    with _programs.enabled(folder):
        yield folder, calls


def _small_call():
    import equinox as eqx
    import jax.numpy as jnp

    from diffhull import _programs

    x = {"a": jnp.arange(3.0), "b": jnp.asarray(0.5)}
    return _programs.run("scaled", eqx.filter_jit(_scaled), x, (2.0, 3))


def _fresh_process(monkeypatch):
    """Forget the programs compiled in this process, as a new process would."""
    from diffhull import _programs

    monkeypatch.setattr(_programs, "_COMPILED", {})


def test_exported_program_is_written_then_loaded_without_tracing(programs, monkeypatch):
    folder, calls = programs
    want = _scaled({"a": np.arange(3.0), "b": 0.5}, (2.0, 3))
    got = _small_call()
    assert calls["export"] == 1 and len(list(folder.glob("scaled-*.jaxexport"))) == 1
    _fresh_process(monkeypatch)
    again = _small_call()
    assert calls["export"] == 1  # deserialised, not traced
    for out in (got, again):
        np.testing.assert_array_equal(out["y"], want["y"])
        assert float(out["n"]) == float(want["n"])


@pytest.mark.parametrize("damage", ["truncated", "flipped", "garbage", "empty", "other entry"])
def test_damaged_or_stale_entry_is_traced_again_silently(programs, monkeypatch, damage):
    import equinox as eqx
    import jax.numpy as jnp

    from diffhull import _programs

    folder, calls = programs
    good = _small_call()
    (path,) = folder.glob("scaled-*.jaxexport")
    blob = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(blob[: len(blob) // 2])
    elif damage == "flipped":
        path.write_bytes(blob[:-100] + bytes([blob[-100] ^ 0xFF]) + blob[-99:])
    elif damage == "garbage":
        path.write_bytes(b"\x00\xff" * 1000)
    elif damage == "empty":
        path.write_bytes(b"")
    else:  # a whole, valid entry exported for other static options, under this name
        _programs.run("scaled", eqx.filter_jit(_scaled), {"a": jnp.arange(3.0), "b": jnp.asarray(0.5)}, (5.0, 3))
        other = [p for p in folder.glob("scaled-*.jaxexport") if p != path]
        path.write_bytes(other[0].read_bytes())
    _fresh_process(monkeypatch)
    exports = calls["export"]
    out = _small_call()
    assert calls["export"] == exports + 1  # traced again
    np.testing.assert_array_equal(out["y"], good["y"])
    _fresh_process(monkeypatch)
    _small_call()
    assert calls["export"] == exports + 1  # and the entry rewritten whole: loaded now


def test_traced_arguments_and_no_folder_take_the_plain_jit(programs):
    import equinox as eqx
    import jax.numpy as jnp

    from diffhull import _programs

    folder, calls = programs
    f = eqx.filter_jit(_scaled)
    traced = jax.jit(lambda a: _programs.run("scaled", f, {"a": a, "b": a[0]}, (2.0, 3))["y"])(np.arange(3.0))
    np.testing.assert_array_equal(traced, np.arange(3.0) * 2.0)
    assert calls["export"] == 0 and not folder.exists()
    with _programs.enabled(folder.parent / "inner"):
        pass
    assert _programs._FOLDER == folder  # the outer block's folder is restored
    with _programs.enabled(folder):  # outside any folder: the plain jitted call
        _programs._FOLDER = None
        out = _programs.run("scaled", f, {"a": jnp.arange(3.0), "b": jnp.asarray(1.0)}, (2.0, 3))
    np.testing.assert_array_equal(out["y"], np.arange(3.0) * 2.0 + 1.0)
    assert calls["export"] == 0 and not folder.exists()


def _differ(run, other):
    """The files (and "stdout") in which two `design` runs differ."""
    (files, out), (other_files, other_out) = run, other
    names = sorted(set(files) | set(other_files))
    return [n for n in names if files.get(n) != other_files.get(n)] + (["stdout"] if out != other_out else [])


_EMITTERS = "DIFFHULL_TEST_FUSION_EMITTERS"


@pytest.mark.slow
def test_command_line_files_identical_with_and_without_exported_programs():
    """The test below, in a new pytest process with XLA:CPU's fusion emitters on, as users
    run them: `conftest.TEST_XLA_FLAGS` turns them off to compile faster, and the older
    emitters compile the exported and the traced design to results that differ at
    round-off (report.json up to 9e-13 relative), where the fusion emitters agree bitwise.
    --slow: it compiles the design twice more in that process (the tests above cover
    writing, loading and retracing exported programs in this one)."""
    import subprocess
    import sys

    flags = [f for f in os.environ.get("XLA_FLAGS", "").split() if not f.startswith("--xla_cpu_use_fusion_emitters")]
    env = dict(os.environ, XLA_FLAGS=" ".join([*flags, "--xla_cpu_use_fusion_emitters=true"]), **{_EMITTERS: "1"})
    here = f"{__file__}::test_files_identical_with_and_without_exported_programs_in_this_process"
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "0", "-p", "no:cacheprovider", here],
                          env=env, capture_output=True, text=True, timeout=900, check=False,
                          cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert proc.returncode == 0 and "1 passed" in proc.stdout, proc.stdout[-3000:] + proc.stderr[-2000:]


@pytest.mark.skipif(os.environ.get(_EMITTERS) != "1",
                    reason="run in a new process by test_command_line_files_identical_with_and_without_exported_programs")
def test_files_identical_with_and_without_exported_programs_in_this_process(tmp_path, monkeypatch, capsys, caplog):
    """The same files from: no exported programs; exporting them; loading them in a new
    process (no tracing); and loading a damaged entry (traced again, nothing shown; the
    reason is logged at DEBUG level, and shown here should an entry be traced again)."""
    import logging
    import re

    caplog.set_level(logging.DEBUG, logger="diffhull._programs")

    from diffhull import _cli, _programs

    calls = _count_exports(monkeypatch)
    folder = tmp_path / "programs"
    monkeypatch.setattr(_cli, "PROGRAMS", str(folder))  # an absolute path: used as it is
    argv = ["design", "--no-closure", "--stl-resolution", "12", "40"]

    def files(out):
        got = {p.name: p.read_bytes() for p in out.iterdir()}
        got["hull.igs"] = re.sub(rb"15H\d{8}\.\d{6}", b"", got["hull.igs"])  # the date
        # STEP: OpenCASCADE numbers its entities with counters of this process; the geometry
        got["hull.step"] = re.findall(rb"CARTESIAN_POINT\([^;]*;|B_SPLINE_SURFACE[^;]*;", got["hull.step"])
        return got

    def design(out, cache):
        monkeypatch.setattr(_programs, "_COMPILED", {})  # a new process
        monkeypatch.setenv("DIFFHULL_CACHE_DIR", cache)
        assert main(argv + ["--out", str(tmp_path / out)]) == 0
        printed = capsys.readouterr()
        assert printed.err == ""
        return files(tmp_path / out), printed.out.splitlines()[1:-1]  # less the time and folder

    plain = design("plain", "off")
    assert calls["export"] == 0 and not folder.exists()
    cache = str(tmp_path / "cache")
    assert _differ(design("exported", cache), plain) == []
    assert calls["export"] == 2  # the design and the hydrostatics
    entries = sorted(folder.glob("*.jaxexport"))
    assert [p.name.split("-")[0] for p in entries] == ["hydrostatics", "stages"]
    caplog.clear()
    assert _differ(design("loaded", cache), plain) == []
    assert calls["export"] == 2, caplog.text  # a repeated command traces neither
    stages = entries[1]
    stages.write_bytes(stages.read_bytes()[:1000])
    assert _differ(design("damaged", cache), plain) == []
    assert calls["export"] == 3  # the damaged one traced again
    assert re.search(r"stages-\w+\.jaxexport: (not loaded|checksum differs|not an entry)", caplog.text), caplog.text
    assert _programs._FOLDER is None  # enabled only while the command ran


def test_hull_view_equal_scales_filling_the_canvas_with_the_waterline(patrol_hull):
    fig = dh.plot_hull(patrol_hull)
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(float) / 255
    dpi, (w_in, h_in) = fig.dpi, fig.get_size_inches()
    axes = fig.get_axes()
    assert len(axes) == 2  # bow and stern views
    for ax in axes:
        box = ax.get_position()
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        per_inch_x, per_inch_y = (x1 - x0) / (box.width * w_in), (y1 - y0) / (box.height * h_in)
        assert per_inch_x == pytest.approx(per_inch_y, rel=1e-9)  # equal scales
        rows = slice(round((1 - box.y1) * h_in * dpi) + 1, round((1 - box.y0) * h_in * dpi) - 1)
        painted = np.any(image[rows] < 0.97, axis=2)
        assert painted.any(axis=0).mean() > 0.95  # the hull spans the width
        assert painted.any(axis=1).mean() > 0.95  # and the view's height
        assert painted.mean() > 0.45  # a solid, not a wireframe
        navy = np.all(np.abs(image[rows] - (0.05, 0.15, 0.45)) < 0.08, axis=2)
        assert navy.sum() > 500  # the design waterline is drawn


def test_curve_and_section_flags_set_the_options(tmp_path):
    """--curves and --sections override a parameter file's [options] (no design is run)."""
    import argparse

    from diffhull._cli import _inputs

    file = tmp_path / "p.toml"
    file.write_text(dh.params_toml(dh.presets.patrol_boat(), dh.DesignOptions(n_ctrl=10)))
    flags = {"params": str(file), "preset": None, "n_stations": None, "n_ctrl": None, "closure": False}
    _, options, _ = _inputs(argparse.Namespace(**flags, curves="fair", sections="flat"))
    assert (options.curves, options.sections, options.n_ctrl) == ("fair", "flat", 10)
    _, options, _ = _inputs(argparse.Namespace(**flags, curves=None, sections=None))
    assert (options.curves, options.sections, options.section_family) == ("paper", "auto", "eq17")
    _, options, _ = _inputs(argparse.Namespace(**flags, curves="fair", sections=None))
    assert (options.sections, options.section_family) == ("auto", "flat")
    _, options, _ = _inputs(argparse.Namespace(**flags, curves="fair", sections="eq17"))
    assert (options.sections, options.section_family) == ("eq17", "eq17")
