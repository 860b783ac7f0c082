"""One front door (issue 17): verbatim user text, no overwrite without --force, exit codes,
--version, --jobs everywhere, examples in every help."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from motionref.cli import app
from motionref.demo import demo_dataset

DEMO_DIR = demo_dataset()

runner = CliRunner()

TRICKY_NAMES = ["take[#zz]", "a[red]b", "100% ünï", "with space [bold]"]


def invoke(*args: str):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture
def tricky(tmp_path: Path) -> Path:
    """A dataset whose motion names are markup-like, unicode and spaced (short demo motions)."""
    dataset = tmp_path / "data set [x]"
    dataset.mkdir()
    for name in TRICKY_NAMES:
        shutil.copytree(DEMO_DIR / "demo_stand", dataset / name)
    return dataset


@pytest.fixture
def mixed(tmp_path: Path) -> Path:
    """Two good motions and one broken one (joint_pos.csv cut in the middle of a row)."""
    dataset = tmp_path / "mixed"
    dataset.mkdir()
    shutil.copytree(DEMO_DIR / "demo_stand", dataset / "a_good")
    shutil.copytree(DEMO_DIR / "demo_squat", dataset / "c_good")
    broken = dataset / "b_broken[1]"
    shutil.copytree(DEMO_DIR / "demo_stand", broken)
    text = (broken / "joint_pos.csv").read_text().splitlines()
    (broken / "joint_pos.csv").write_text("\n".join(text[:5] + ["0.1,nan,abc"] + text[6:]) + "\n")
    (broken / "body_quat.csv").write_text("")
    return dataset


# ---- 1. user text printed verbatim -------------------------------------------------------------
@pytest.mark.parametrize("command", [["validate"], ["info"], ["check", "--no-self-collision"]])
def test_names_print_verbatim(tricky, command):
    result = invoke(*command, tricky)
    assert result.exception is None or isinstance(result.exception, SystemExit)
    for name in TRICKY_NAMES:
        assert name in result.output, (name, result.output)
    assert "[x]" in result.output  # the dataset path (data set [x]), escaped too


def test_json_keeps_names_as_they_are(tricky):
    result = invoke("validate", tricky, "--json")
    assert [m["name"] for m in json.loads(result.stdout)["motions"]] == sorted(TRICKY_NAMES)


def test_convert_pickle_keys_with_brackets_print_verbatim(tmp_path):
    from motionref.formats.sonic_pkl import write_sonic_pickle
    from motionref.io import load_motion

    motion = load_motion(DEMO_DIR / "demo_stand")
    source = tmp_path / "in.pkl"
    write_sonic_pickle([motion.copy(name="take[#zz]"), motion.copy(name="[/red]")], source)
    result = invoke("convert", source, tmp_path / "out")
    assert "MarkupError" not in result.output and result.exception is None or isinstance(result.exception, SystemExit)
    assert "[/red]" in result.output  # the unsafe-looking name is reported as it is
    assert (tmp_path / "out" / "take[#zz]").is_dir()


def test_render_skipped_motion_name_is_verbatim(mixed, tmp_path):
    result = invoke("render", mixed, "--out", tmp_path / "sheet.png", "--width", "64", "--height", "48")
    assert result.exit_code == 1, result.output
    assert "b_broken[1]" in result.output
    assert (tmp_path / "sheet.png").is_file()


# ---- 2. no overwrite without --force -----------------------------------------------------------
def _existing(tmp_path: Path, name: str, folder: bool = False) -> Path:
    path = tmp_path / name
    if folder:
        path.mkdir()
        (path / "keep.txt").write_text("mine")
    else:
        path.write_text("mine")
    return path


@pytest.mark.parametrize(
    ("args", "target", "folder"),
    [
        (["render", "{demo}/demo_stand", "--out", "{t}", "--width", "32", "--height", "24"], "x.png", False),
        (["check", "{demo}/demo_stand", "--report", "{t}", "--no-self-collision"], "r.html", False),
        (["simulate", "{demo}/demo_stand", "--report", "{t}"], "s.html", False),
        (["generate", "stand", "{t}"], "gen", True),
        (["edit", "mirror", "{demo}/demo_stand", "{t}"], "mir", True),
        (["export", "{demo}/demo_stand", "{t}", "--to", "sonic-pkl"], "x.pkl", False),
        (["demo", "{t}"], "democopy", True),
    ],
)
def test_no_overwrite_without_force(tmp_path, args, target, folder):
    path = _existing(tmp_path, target, folder)
    result = invoke(*[a.format(demo=DEMO_DIR, t=path) for a in args])
    assert result.exit_code == 2, result.output
    assert "--force" in result.output
    if folder:
        assert (path / "keep.txt").read_text() == "mine"
    else:
        assert path.read_text() == "mine"


def test_fk_and_export_dataset_refuse_existing_motions(tmp_path):
    out = tmp_path / "out"
    assert invoke("fk", DEMO_DIR, out).exit_code == 0
    before = (out / "demo_stand" / "joint_pos.csv").read_bytes()
    result = invoke("fk", DEMO_DIR, out)
    assert result.exit_code == 2 and "--force" in result.output
    assert (out / "demo_stand" / "joint_pos.csv").read_bytes() == before
    npz = tmp_path / "npz"
    assert invoke("export", DEMO_DIR, npz).exit_code == 0
    assert invoke("export", DEMO_DIR, npz).exit_code == 2


def test_force_overwrites(tmp_path):
    path = _existing(tmp_path, "x.png")
    result = invoke("render", DEMO_DIR / "demo_stand", "--out", path, "--width", "32", "--height", "24", "--force")
    assert result.exit_code == 0, result.output
    assert path.read_bytes()[:4] == b"\x89PNG"


# ---- 3. exit codes -----------------------------------------------------------------------------
BATCH = {
    "validate": [],
    "check": ["--no-self-collision"],
    "simulate": [],
    "render": ["--out", "{out}.png", "--width", "32", "--height", "24"],
    "fk": ["{out}"],
    "export": ["{out}"],
}


@pytest.mark.parametrize("command", sorted(BATCH))
def test_empty_or_mistyped_folder_is_exit_2(tmp_path, command):
    empty = tmp_path / "empty"
    empty.mkdir()
    for path in (empty, tmp_path / "typo"):
        extra = [a.format(out=tmp_path / "o") for a in BATCH[command]]
        result = invoke(command, path, *extra)
        assert result.exit_code == 2, (command, path, result.output)
        assert "all motions load" not in result.output and "Traceback" not in result.output


@pytest.mark.parametrize("command", sorted(BATCH))
def test_one_broken_motion_is_exit_1_and_the_good_ones_are_done(mixed, tmp_path, command):
    out = tmp_path / "out"
    extra = [a.format(out=out) for a in BATCH[command]]
    if command in ("check", "simulate", "validate"):
        extra.append("--json")
    result = invoke(command, mixed, *extra)
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    if command == "validate":
        by_name = {m["name"]: m for m in json.loads(result.stdout)["motions"]}
        assert by_name["a_good"]["errors"] == [] and by_name["b_broken[1]"]["errors"]
    elif command == "check":
        by_name = {m["name"]: m for m in json.loads(result.stdout)["motions"]}
        assert set(by_name) == {"a_good", "b_broken[1]", "c_good"}
        assert any(f["code"] == "load_error" for f in by_name["b_broken[1]"]["findings"])
    elif command == "simulate":
        data = json.loads(result.stdout)
        assert sorted(m["name"] for m in data["motions"]) == ["a_good", "c_good"]
        assert [s["name"] for s in data["skipped"]] == ["b_broken[1]"]
    elif command == "render":
        assert Path(f"{out}.png").is_file()
    elif command == "fk":
        assert (out / "a_good" / "joint_pos.csv").is_file() and (out / "c_good" / "joint_pos.csv").is_file()
        assert not (out / "b_broken[1]").exists()
    elif command == "export":
        assert (out / "a_good.npz").is_file() and (out / "c_good.npz").is_file()
        assert not (out / "b_broken[1].npz").exists()


def test_edit_trim_without_a_range_is_refused(tmp_path):
    result = invoke("edit", "trim", DEMO_DIR / "demo_stand", tmp_path / "t")
    assert result.exit_code == 2 and "nothing to trim" in result.output
    assert not (tmp_path / "t").exists()


def test_concat_takes_the_output_last_and_keeps_the_old_order(tmp_path):
    new = invoke("edit", "concat", DEMO_DIR / "demo_stand", DEMO_DIR / "demo_squat", tmp_path / "new")
    assert new.exit_code == 0, new.output
    old = invoke("edit", "concat", DEMO_DIR / "demo_stand", tmp_path / "old", DEMO_DIR / "demo_squat")
    assert old.exit_code == 0, old.output
    assert "deprecated" in old.output
    for name in ("joint_pos.csv", "body_pos.csv"):
        assert (tmp_path / "new" / name).read_bytes() == (tmp_path / "old" / name).read_bytes()


# ---- 5. version, --jobs, examples ----------------------------------------------------------------
def test_version():
    from motionref import __version__

    result = invoke("--version")
    assert result.exit_code == 0 and result.output.strip() == f"motionref {__version__}"


def _commands():
    import typer.main

    group = typer.main.get_command(app)
    for name, command in group.commands.items():
        if hasattr(command, "commands"):
            for sub, subcommand in command.commands.items():
                yield f"{name} {sub}", subcommand
        else:
            yield name, command


def test_every_command_has_an_example_and_batch_commands_have_jobs():
    batch = {"validate", "check", "simulate", "render", "fk", "export", "convert", "retarget",
             *(f"edit {op}" for op in ("trim", "concat", "mirror", "ground", "recenter", "speed", "pad"))}
    seen = set()
    for name, command in _commands():
        seen.add(name)
        assert "Example" in (command.epilog or ""), name
        options = {opt for p in command.params for opt in getattr(p, "opts", [])}
        if name in batch:
            assert {"--jobs", "-j", "--executor", "--ray-address"} <= options, name
        if "--force" in options:
            assert [p for p in command.params if "--force" in p.opts][0].help.startswith("Overwrite existing outputs"), name
    assert batch <= seen


def test_help_groups_commands():
    result = invoke("--help")
    for panel in ("Format", "Create", "Verify", "Play and deploy"):
        assert panel in result.output
    assert "validate, inspect, convert, compute kinematics" not in result.output


def test_shared_flags_have_one_default():
    defaults: dict[str, set] = {}
    for _name, command in _commands():
        for p in command.params:
            for opt in getattr(p, "opts", []):
                if opt in ("--harness", "--realtime", "--check", "--jobs"):
                    defaults.setdefault(opt, set()).add(repr(p.default))
    assert all(len(v) == 1 for v in defaults.values()), defaults


def test_ctrl_c_prints_one_line_and_exits_130(monkeypatch, capsys):
    import importlib

    from motionref.cli import main

    format_commands = importlib.import_module("motionref.cli.format")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(format_commands, "run_validate", interrupted)
    with pytest.raises(SystemExit) as stop:
        main(["validate", str(DEMO_DIR)])
    assert stop.value.code == 130
    captured = capsys.readouterr()
    assert "interrupted" in captured.err and "Traceback" not in captured.err


def test_main_keeps_exit_codes_and_usage_errors(capsys):
    from motionref.cli import main

    for argv, code in ((["validate", str(DEMO_DIR)], 0), (["validate"], 2), (["--bogus"], 2), (["--version"], 0)):
        with pytest.raises(SystemExit) as stop:
            main(argv)
        assert stop.value.code == code, argv


def test_record_and_convert_refuse_existing_outputs(tmp_path):
    log_dir = tmp_path / "log"
    assert invoke("export", DEMO_DIR / "demo_stand", log_dir, "--to", "qpos").exit_code == 0
    target = _existing(tmp_path, "take", folder=True)
    result = invoke("record", log_dir / "demo_stand.npz", target)
    assert result.exit_code == 2 and "--force" in result.output
    assert (target / "keep.txt").read_text() == "mine"
    pkl = tmp_path / "all.pkl"
    assert invoke("export", DEMO_DIR, pkl, "--to", "sonic-pkl").exit_code == 0
    out = tmp_path / "converted"
    (out / "demo_stand").mkdir(parents=True)
    (out / "demo_stand" / "keep.txt").write_text("mine")
    result = invoke("convert", pkl, out)
    assert result.exit_code == 2 and "--force" in result.output
    assert (out / "demo_stand" / "keep.txt").read_text() == "mine"
