"""Bad input through the user-facing commands, as a user runs them.

Each case copies the session's demo dataset (hard links), corrupts one file, runs `gesture.train`,
`gesture.generate`, `gesture.evaluate` or `gesture.synthetic`, and checks what the user sees: exit
status 2 and one `error:` line naming the file and the problem, no traceback (`debug=true` shows
one), or a run that works. Most cases run the command's job in this process, composed and reported
as its `main` does (`run`); those whose behaviour is the process itself (Hydra's own folder
callbacks and override errors, a printed traceback, one training and one generation row that prove
the exit status) run it in a subprocess (`run_process`). docs/bad_input.md is this matrix as a table.
"""

from __future__ import annotations

import io
import json
import logging
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import torch
from scipy.signal import resample_poly

from gesture.audio import feature_frame_count
from gesture.cli import run_reporting_input_errors
from gesture.config import compose_config
from gesture.evaluate import run as evaluate
from gesture.generate import generate
from gesture.motion import GENEA_56, joint_positions, read_bvh
from gesture.motion.representation import FEATURES_PER_JOINT
from gesture.synthetic.__main__ import build
from gesture.train import train
from tests.demo_training import TINY_NET, environment

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
# A checkpoint of another pose width: the first 50 of the 56 pose joints.
NARROW_JOINTS = GENEA_56[:50]
NARROW = [
    f"data.pose_joints=[{','.join(NARROW_JOINTS)}]",
    f"model.decoder.pose_dim={FEATURES_PER_JOINT * len(NARROW_JOINTS)}",
]
TRAIN_RECORDING = "trn_demo_001"

# `python -m MODULE` -> (its root config, its job), as the module's `main` runs them.
JOBS: dict[str, tuple[str, Callable]] = {
    "gesture.train": ("train", train),
    "gesture.generate": ("generate", generate),
    "gesture.evaluate": ("evaluate", evaluate),
    "gesture.synthetic": ("synthetic", build),
}


@pytest.fixture(autouse=True)
def one_thread():
    """One torch thread, as the subprocesses run (OMP_NUM_THREADS=1): small nets on a shared
    machine run many times faster without thread hand-offs."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def run_process(*command: str) -> subprocess.CompletedProcess:
    """Run `python -m ...` in the repository, unbuffered, on one thread."""
    return subprocess.run(
        [sys.executable, "-m", *command],
        cwd=REPO,
        capture_output=True,
        text=True,
        env=environment(),
        timeout=300,
    )


def run(module: str, *overrides: str) -> subprocess.CompletedProcess:
    """`python -m module overrides` in this process: the config composed (a run folder, for a command
    that makes one, `paths.log_dir/<task>/<experiment>/runs/in_process`, as Hydra would name it), the
    job run and its input errors reported as the module's `main` does; stdout, and stderr with the
    log records of `gesture`, captured; the exit status 2 of a reported error or 0."""
    config_name, job = JOBS[module]
    has_run_folder = "paths" in compose_config(config_name, [])
    cfg = compose_config(config_name, [*overrides, *(["paths.output_dir=unset"] if has_run_folder else [])])
    if has_run_folder:
        task, experiment = cfg.task_name, cfg.get("experiment_name", "default")
        cfg.paths.output_dir = f"{cfg.paths.log_dir}/{task}/{experiment}/runs/in_process"
    stdout, stderr = io.StringIO(), io.StringIO()
    handler = logging.StreamHandler(stderr)
    logger = logging.getLogger("gesture")
    level, logger.level = logger.level, logging.INFO
    logger.addHandler(handler)
    returncode = 0
    try:
        with redirect_stdout(stdout), redirect_stderr(stderr):
            run_reporting_input_errors(lambda: job(cfg), debug=False)
    except SystemExit as stopped:
        returncode = stopped.code
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    return subprocess.CompletedProcess([module, *overrides], returncode, stdout.getvalue(), stderr.getvalue())


def error_line(done: subprocess.CompletedProcess) -> str:
    """The one `error:` line of a command that stopped on bad input (exit 2, no traceback)."""
    output = done.stdout + done.stderr
    assert done.returncode == 2, output[-3000:]
    assert "Traceback" not in output, output[-3000:]
    lines = [line for line in done.stderr.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, done.stderr[-3000:]
    return lines[0]


def assert_error(done: subprocess.CompletedProcess, names: Path | str, problem: str) -> None:
    """One error line that names `names` (a file or folder) and matches the regex `problem`."""
    line = error_line(done)
    assert str(names) in line, line
    assert re.search(problem, line), line


def train_command(root: Path, log_dir: Path, cache: Path, *overrides: str) -> list[str]:
    """One demo epoch of the tiny net on `root` as it is (no demo builder), CSV logs under `log_dir`."""
    return [
        "gesture.train", "+experiment=demo", f"data.root={root}", "data.builder=null", f"data.cache_dir={cache}",
        f"paths.log_dir={log_dir}", "trainer.max_epochs=1", "logger=csv", "data.val_free_run_sentences=2", "data.val_recordings=1",
        *TINY_NET, *overrides,
    ]  # fmt: skip


def train_checkpoint(root: Path, log_dir: Path, cache: Path, *overrides: str) -> Path:
    done = run(*train_command(root, log_dir, cache, *overrides))
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    (checkpoint,) = log_dir.glob("train/demo/runs/*/checkpoints/last.ckpt")
    return checkpoint


def link_or_copy(source: str, target: str) -> None:
    try:
        os.link(source, target)
    except OSError:
        shutil.copy2(source, target)


def replace_file(path: Path, data: bytes | str) -> None:
    """Give `path` new contents without touching the file it was linked to."""
    path.unlink(missing_ok=True)
    path.write_bytes(data.encode() if isinstance(data, str) else data)


@pytest.fixture(scope="module")
def tiny_run(demo_dataset, demo_cache, tmp_path_factory) -> tuple[Path, Path]:
    """One epoch of the tiny net on the demo dataset: (its last.ckpt, the feature cache it filled)."""
    return train_checkpoint(demo_dataset, tmp_path_factory.mktemp("tiny_run"), demo_cache), demo_cache


@pytest.fixture(scope="module")
def tiny_checkpoint(tiny_run) -> Path:
    return tiny_run[0]


@pytest.fixture(scope="module")
def cache(tiny_run) -> Path:
    """The module's feature cache, already holding every demo recording: entries are keyed by
    content, so the copies of the dataset find all but their corrupted recording there."""
    return tiny_run[1]


@pytest.fixture
def dataset(demo_dataset, tmp_path) -> Path:
    """A private copy of the demo dataset (hard links: replace files with `replace_file`)."""
    root = tmp_path / "data"
    shutil.copytree(demo_dataset, root, copy_function=link_or_copy)
    return root


@pytest.fixture(scope="module")
def narrow_checkpoint(demo_dataset, cache, tmp_path_factory) -> Path:
    """last.ckpt of one epoch of the tiny net on 50 pose joints (pose width 600, not 672)."""
    return train_checkpoint(demo_dataset, tmp_path_factory.mktemp("narrow_run"), cache, *NARROW)


# ----- training data: one corrupt file -> one line naming it ---------------------------------------


def bvh_of(root: Path) -> Path:
    return root / "trn" / "bvh" / f"{TRAIN_RECORDING}.bvh"


def wav_of(root: Path) -> Path:
    return root / "trn" / "wav" / f"{TRAIN_RECORDING}.wav"


def tsv_of(root: Path) -> Path:
    return root / "trn" / "tsv" / f"{TRAIN_RECORDING}.tsv"


def binary_bvh(root: Path) -> Path:
    replace_file(bvh_of(root), np.random.default_rng(0).bytes(4000))
    return bvh_of(root)


def truncated_bvh(root: Path) -> Path:
    data = bvh_of(root).read_bytes()
    replace_file(bvh_of(root), data[: len(data) // 2])
    return bvh_of(root)


def bvh_at_120_fps(root: Path, claimed_fps: int = 120) -> Path:
    """The same motion at 120 fps (each frame four times), as motion capture often comes, its Frame
    Time claiming `claimed_fps`."""
    lines = bvh_of(root).read_text().splitlines()
    frame_time = next(k for k, line in enumerate(lines) if line.startswith("Frame Time:"))
    frames = [line for line in lines[frame_time + 1 :] if line.strip()]
    header = [*lines[: frame_time - 1], f"Frames: {4 * len(frames)}", f"Frame Time: {1 / claimed_fps:.7f}"]
    replace_file(bvh_of(root), "\n".join([*header, *(line for line in frames for _ in range(4))]) + "\n")
    return bvh_of(root)


def bvh_with_wrong_frame_time(root: Path) -> Path:
    """120 fps motion whose Frame Time claims 24 fps, as some BEAT files do."""
    return bvh_at_120_fps(root, claimed_fps=24)


def renamed_joint_bvh(root: Path) -> Path:
    """Another skeleton: the right wrist is called RightHand."""
    replace_file(bvh_of(root), bvh_of(root).read_text().replace("b_r_wrist", "RightHand"))
    return bvh_of(root)


def nan_in_bvh(root: Path) -> Path:
    lines = bvh_of(root).read_text().split("\n")
    middle = lines.index(next(line for line in lines if line.startswith("Frame Time"))) + 100
    values = lines[middle].split()
    values[4] = "nan"
    lines[middle] = " ".join(values)
    replace_file(bvh_of(root), "\n".join(lines))
    return bvh_of(root)


def nan_in_wav(root: Path) -> Path:
    samples, rate = sf.read(wav_of(root), dtype="float32")
    samples[rate] = np.nan
    wav_of(root).unlink()
    sf.write(wav_of(root), samples, rate, subtype="FLOAT")
    return wav_of(root)


def not_audio_wav(root: Path) -> Path:
    replace_file(wav_of(root), np.random.default_rng(1).bytes(20000))
    return wav_of(root)


def transcript_of_other_audio(root: Path) -> Path:
    """The words of a recording that runs 100 s longer."""
    rows = [line.split("\t") for line in tsv_of(root).read_text().splitlines()]
    replace_file(
        tsv_of(root), "".join(f"{float(s) + 100:.3f}\t{float(e) + 100:.3f}\t{w}\n" for s, e, w in rows)
    )
    return tsv_of(root)


def val_without_sentences(root: Path) -> Path:
    """Every validation transcript holds one 50 ms word: no sentence is long enough."""
    for tsv in (root / "val" / "tsv").glob("*.tsv"):
        replace_file(tsv, "1.000\t1.050\thm\n")
    return root / "val"


def train_without_motion(root: Path) -> Path:
    for bvh in (root / "trn" / "bvh").glob("*.bvh"):
        bvh.unlink()
    return root / "trn"


@dataclass(frozen=True)
class BadData:
    corrupt: Callable[[Path], Path]
    problem: str


BAD_TRAINING_DATA = {
    "binary BVH": BadData(binary_bvh, "not UTF-8 text"),
    "truncated BVH": BadData(truncated_bvh, r"found \d+ \(truncated file\?\)"),
    "BVH whose Frame Time is wrong": BadData(bvh_with_wrong_frame_time, r"Frame Time says 24\.00 fps.*implies 1[12]\d\.\d\d fps.*motion_fps_override="),
    "BVH of another skeleton": BadData(renamed_joint_bvh, r"2 of 56 joints are not in this skeleton \(b_r_wrist_twist, b_r_wrist;.*skeleton mismatch"),
    "NaN in BVH": BadData(nan_in_bvh, r"line \d+: 'nan' is not a finite number"),
    "NaN in WAV": BadData(nan_in_wav, "non-finite samples"),
    "WAV that is not audio": BadData(not_audio_wav, "not a readable audio file"),
    "transcript of other audio": BadData(transcript_of_other_audio, "transcript and audio do not match"),
    "split without usable sentences": BadData(val_without_sentences, "no usable sentences"),
    "split without motion": BadData(train_without_motion, r"without bvh/NAME\.bvh.*no usable recording"),
}  # fmt: skip


# The row run as a real process: the one-line error and exit status 2 of `python -m gesture.train`.
IN_A_PROCESS = "binary BVH"


@pytest.mark.parametrize("case", BAD_TRAINING_DATA.keys())
def test_bad_training_data_stops_with_one_line(case, dataset, cache, tmp_path):
    bad = BAD_TRAINING_DATA[case].corrupt(dataset)
    command = train_command(dataset, tmp_path / "logs", cache)
    done = run_process(*command) if case == IN_A_PROCESS else run(*command)
    assert_error(done, bad, BAD_TRAINING_DATA[case].problem)


def test_bvh_of_a_real_other_skeleton(shared_data, dataset, cache, tmp_path):
    """ZEGGS motion capture (75 joints, root Hips) where a GENEA-skeleton BVH belongs."""
    replace_file(bvh_of(dataset), (shared_data / "zeggs_unifiedgesture/067_Speech_2_x_1_0.bvh").read_bytes())
    done = run(*train_command(dataset, tmp_path / "logs", cache))
    assert_error(done, bvh_of(dataset), r"root 'Hips', 75 joints.*skeleton mismatch: set data\.pose_joints")


def test_recording_without_motion_is_reported_and_training_goes_on(dataset, cache, tmp_path):
    bvh_of(dataset).unlink()
    done = run(*train_command(dataset, tmp_path / "logs", cache))
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"1 without bvh/NAME.bvh: {TRAIN_RECORDING}" in done.stdout + done.stderr
    assert list((tmp_path / "logs").glob("train/demo/runs/*/checkpoints/last.ckpt"))


def test_unwritable_cache_folder(dataset, cache, tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the cache folder should go")
    done = run(*train_command(dataset, tmp_path / "logs", cache, f"data.cache_dir={blocker}"))
    assert_error(
        done, blocker, r"cannot create the feature cache folder \(data\.cache_dir\): a file is in the way"
    )


@pytest.mark.parametrize("multirun", [False, True], ids=["run", "sweep"])
def test_run_folder_that_cannot_be_created(multirun, dataset, cache, tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the runs should go")
    command = train_command(dataset, blocker / "logs", cache)
    done = run_process(command[0], *(["-m"] if multirun else []), *command[1:])
    kind = "sweep" if multirun else "run"
    assert_error(done, blocker / "logs", rf"cannot create the {kind} folder: a file is in the way")


def test_evaluate_output_that_cannot_be_created(demo_dataset, tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    natural = demo_dataset / "val" / "bvh"
    done = run_process(*evaluate_command(natural, natural, blocker / "report"))
    assert_error(done, blocker / "report", r"cannot create the run folder: a file is in the way")


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA device")
def test_gpu_trainer_without_a_gpu(dataset, cache, tmp_path):
    done = run(*train_command(dataset, tmp_path / "logs", cache, "trainer=gpu"))
    assert_error(done, "trainer.accelerator=gpu", r"no CUDA device is available.*use trainer=cpu")


def test_a_model_setting_refused_when_the_model_is_built(demo_dataset, tmp_path):
    done = run(
        *train_command(demo_dataset, tmp_path / "logs", tmp_path / "cache", "model.cuda_graph_cache=-1")
    )
    assert_error(done, "model.cuda_graph_cache", r"must be >= 0 or null \(no bound\), got -1")


# ----- resuming from a bad checkpoint ------------------------------------------------------------------


def truncated_copy(checkpoint: Path, target: Path) -> Path:
    target.write_bytes(checkpoint.read_bytes()[: checkpoint.stat().st_size // 2])
    return target


def test_resume_from_truncated_checkpoint(tiny_checkpoint, demo_dataset, cache, tmp_path):
    bad = truncated_copy(tiny_checkpoint, tmp_path / "last.ckpt")
    done = run(*train_command(demo_dataset, tmp_path / "logs", cache, f"ckpt_path={bad}"))
    assert_error(done, bad, r"not a readable checkpoint \(truncated or corrupt file\?\)")


def test_resume_from_checkpoint_of_another_pose_width(narrow_checkpoint, demo_dataset, cache, tmp_path):
    done = run(*train_command(demo_dataset, tmp_path / "logs", cache, f"ckpt_path={narrow_checkpoint}"))
    assert_error(
        done,
        narrow_checkpoint,
        r"cannot resume: the weights do not fit the configured net \(pose width 672.*weight \S+ has shape \(600,",
    )


# ----- generation -------------------------------------------------------------------------------------


def generate_command(checkpoint: Path, source: Path, output: Path, *overrides: str) -> list[str]:
    return [
        "gesture.generate", f"checkpoint={checkpoint}", f"input={source}", f"output={output}",
        f"paths.log_dir={output.parent / 'logs'}", "progress=false", "threads=1", *overrides,
    ]  # fmt: skip


@pytest.fixture(scope="module")
def speech(demo_dataset, tmp_path_factory) -> Path:
    """Ten seconds of the demo's validation speech (44.1 kHz mono)."""
    samples, rate = sf.read(demo_dataset / "val" / "wav" / "val_demo_000.wav", dtype="float32")
    path = tmp_path_factory.mktemp("speech") / "speech.wav"
    sf.write(path, samples[: 10 * rate], rate)
    return path


def test_truncated_checkpoint(tiny_checkpoint, speech, tmp_path):
    bad = truncated_copy(tiny_checkpoint, tmp_path / "last.ckpt")
    done = run_process(*generate_command(bad, speech, tmp_path / "out"))
    assert_error(done, bad, r"not a readable checkpoint \(truncated or corrupt file\?\)")


def test_debug_true_shows_the_traceback(tiny_checkpoint, speech, tmp_path):
    bad = truncated_copy(tiny_checkpoint, tmp_path / "last.ckpt")
    done = run_process(*generate_command(bad, speech, tmp_path / "out", "debug=true"))
    assert done.returncode != 0
    assert "Traceback" in done.stderr and "InputError" in done.stderr and str(bad) in done.stderr


def test_checkpoint_with_weights_of_another_pose_width(tiny_checkpoint, narrow_checkpoint, speech, tmp_path):
    """The weights of a 600-wide net under the config and statistics of a 672-wide one."""
    content = torch.load(tiny_checkpoint, map_location="cpu", weights_only=True)
    content["state_dict"] = torch.load(narrow_checkpoint, map_location="cpu", weights_only=True)["state_dict"]
    bad = tmp_path / "mixed.ckpt"
    torch.save(content, bad)
    done = run(*generate_command(bad, speech, tmp_path / "out"))
    assert_error(done, bad, r"do not fit the net of the checkpoint's own config .*has shape \(600,")


def test_checkpoint_of_another_pose_width_generates_the_whole_skeleton(narrow_checkpoint, speech, tmp_path):
    done = run(*generate_command(narrow_checkpoint, speech, tmp_path / "out"))
    assert done.returncode == 0, done.stderr[-3000:]
    motion = read_bvh(tmp_path / "out" / "speech.bvh")
    assert len(motion.joint_names) == 83 and motion.num_frames == 10 * 30
    assert np.isfinite(motion.values).all()


def test_output_folder_blocked_by_a_file(tiny_checkpoint, speech, tmp_path):
    blocker = tmp_path / "results"
    blocker.write_text("a file where the output folder should go")
    done = run(
        *generate_command(tiny_checkpoint, speech, blocker / "bvh", f"paths.log_dir={tmp_path / 'logs'}")
    )
    assert_error(done, blocker / "bvh", "cannot create the output folder: a file is in the way")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_output_folder(tiny_checkpoint, speech, tmp_path):
    output = tmp_path / "read_only"
    output.mkdir(mode=0o555)
    done = run(*generate_command(tiny_checkpoint, speech, output))
    assert_error(done, output, "the output folder is not writable")


def test_unreadable_file_among_good_ones(tiny_checkpoint, speech, tmp_path):
    """The readable files are written; the error line names the one that was skipped."""
    inputs = tmp_path / "speech"
    inputs.mkdir()
    shutil.copy(speech, inputs / "good.wav")
    (inputs / "empty.wav").write_bytes(b"")
    done = run(*generate_command(tiny_checkpoint, inputs, tmp_path / "out"))
    assert_error(done, inputs / "empty.wav", r"1 of 2 audio files skipped, 1 written.*empty \(0 bytes\)")
    assert read_bvh(tmp_path / "out" / "good.bvh").num_frames == 10 * 30
    assert not (tmp_path / "out" / "empty.bvh").exists()


def test_unknown_generate_key_names_the_key(tiny_checkpoint, speech, tmp_path):
    done = run_process(*generate_command(tiny_checkpoint, speech, tmp_path / "out", "smoothing=2"))
    assert_error(done, "smoothing", r"not a setting of conf/generate\.yaml \(nearest: smoothing_sigma")
    assert not (tmp_path / "logs").exists()  # refused before Hydra made a run folder


def write_odd_audio(speech: Path, folder: Path) -> dict[str, tuple[int, int]]:
    """Stereo 22.05 kHz, mono 16 kHz 8-bit and silent copies of `speech`; name -> (samples, rate)."""
    samples, rate = sf.read(speech, dtype="float32")
    folder.mkdir()
    stereo = np.stack([samples, 0.5 * samples], axis=1)[::2]
    sf.write(folder / "stereo_22k.wav", stereo, rate // 2)
    sf.write(folder / "mono_16k_8bit.wav", resample_poly(samples, 160, 441), 16000, subtype="PCM_U8")
    sf.write(folder / "silent.wav", np.zeros_like(samples), rate)
    return {path.stem: (sf.info(path).frames, sf.info(path).samplerate) for path in folder.glob("*.wav")}


def test_stereo_other_rate_and_silent_audio_work(tiny_checkpoint, speech, tmp_path):
    expected = write_odd_audio(speech, tmp_path / "speech")
    done = run(*generate_command(tiny_checkpoint, tmp_path / "speech", tmp_path / "out"))
    assert done.returncode == 0, done.stderr[-3000:]
    for name, (samples, rate) in expected.items():
        motion = read_bvh(tmp_path / "out" / f"{name}.bvh")
        assert motion.num_frames == feature_frame_count(samples, rate, 30), name
        assert np.isfinite(motion.values).all(), name


def test_mp3_data_in_a_wav_name_works(tiny_checkpoint, shared_data, tmp_path):
    source = shared_data / "beat_pantomatrix/2_scott_0_103_103_28s.wav"
    done = run(*generate_command(tiny_checkpoint, source, tmp_path / "out"))
    assert done.returncode == 0, done.stderr[-3000:]
    info = sf.info(source)
    assert read_bvh(tmp_path / "out" / f"{source.stem}.bvh").num_frames == feature_frame_count(
        info.frames, info.samplerate, 30
    )


# ----- evaluation -------------------------------------------------------------------------------------


def evaluate_command(natural: Path, generated: Path, output: Path) -> list[str]:
    return [
        "gesture.evaluate",
        f"natural={natural}",
        f"generated={generated}",
        f"output={output}",
        "fgd=null",
    ]


def test_evaluate_truncated_generated_bvh(demo_dataset, tmp_path):
    generated = tmp_path / "generated"
    shutil.copytree(demo_dataset / "val" / "bvh", generated, copy_function=link_or_copy)
    bad = generated / "val_demo_001.bvh"
    replace_file(bad, bad.read_bytes()[:50000])
    done = run(*evaluate_command(demo_dataset / "val" / "bvh", generated, tmp_path / "report"))
    assert_error(done, bad, "truncated file")


def test_evaluate_natural_motion_at_120_fps_resamples_it(dataset, tmp_path):
    """Natural motion at 120 fps (each frame four times) is resampled to the metrics' 30 fps: it then
    scores as its 30 fps self."""
    generated = tmp_path / "generated"
    shutil.copytree(dataset / "trn" / "bvh", generated)
    original = bvh_of(dataset).read_bytes()
    bad = bvh_at_120_fps(dataset)
    done = run(*evaluate_command(bad.parent, generated, tmp_path / "report"))
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"{bad}: motion resampled from 120 to the metrics' 30 fps" in done.stderr
    replace_file(bad, original)
    assert run(*evaluate_command(bad.parent, generated, tmp_path / "report_30")).returncode == 0
    metrics = [json.loads((tmp_path / name / "metrics.json").read_text()) for name in ("report", "report_30")]
    assert metrics[0] == metrics[1]


# ----- the demo data builder --------------------------------------------------------------------------


def test_demo_builder_refuses_a_folder_that_is_not_a_demo_dataset(tmp_path):
    (tmp_path / "notes.txt").write_text("my own files")
    done = run("gesture.synthetic", f"output={tmp_path}", "minutes=1")
    assert_error(
        done,
        tmp_path,
        r"not a demo dataset.*choose another folder \(data\.root, or output= of python -m gesture\.synthetic\)",
    )
    assert (tmp_path / "notes.txt").read_text() == "my own files"


def test_demo_builder_refuses_recordings_too_short(tmp_path):
    done = run("gesture.synthetic", f"output={tmp_path / 'demo'}", "minutes=0.1")
    assert_error(done, "demo dataset", r"recordings of 6\.0 s, but each needs at least 15\.0 s")
    assert not (tmp_path / "demo").exists()


@pytest.mark.parametrize("inside", [False, True], ids=["the folder", "a folder above"])
def test_demo_builder_refuses_a_file_as_folder(tmp_path, inside):
    blocker = tmp_path / "demo"
    blocker.write_text("a file")
    target = blocker / "sub" if inside else blocker
    problem = "a file is in the way" if inside else "not a folder"
    done = run("gesture.synthetic", f"output={target}", "minutes=1")
    assert_error(done, blocker, f"{problem}.*choose another folder")


# ----- silence, with the session's trained demo model (last: its training rebuilds the demo data) -----


def mean_joint_speed(bvh: Path) -> float:
    """Mean frame-to-frame speed over joints and frames, cm/s."""
    motion = read_bvh(bvh)
    positions = joint_positions(motion)
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=-1).mean() * motion.fps)


def test_silence_gives_near_rest_motion(demo_checkpoint, speech, tmp_path):
    """The (session's) trained demo model: silence moves far less than speech of the same length."""
    inputs = tmp_path / "speech"
    inputs.mkdir()
    shutil.copy(speech, inputs / "speech.wav")
    samples, rate = sf.read(speech, dtype="float32")
    sf.write(inputs / "silent.wav", np.zeros_like(samples), rate)
    done = run(*generate_command(demo_checkpoint, inputs, tmp_path / "out"))
    assert done.returncode == 0, done.stderr[-3000:]
    silent, spoken = (mean_joint_speed(tmp_path / "out" / f"{n}.bvh") for n in ("silent", "speech"))
    print(f"mean joint speed: silence {silent:.2f} cm/s, speech {spoken:.2f} cm/s")
    assert silent < 0.2 * spoken
