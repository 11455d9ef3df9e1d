"""The benchmark suite's target summary: what RESULTS.md opens with."""

from __future__ import annotations

import importlib
import inspect
import sys
import types
from pathlib import Path

import torch

from experiments import run_benchmarks
from experiments.targets import BenchReport, Target, targets_table
from gesture.decoding import build_decoding
from gesture.decoding.look_ahead import LookAheadSteps


def test_targets_know_which_way_is_better() -> None:
    assert Target("rtf", 0.029, 0.03).met
    assert not Target("rtf", 0.031, 0.03).met
    assert Target("speed-up", 6.0, 5.0, "{:.1f}x", higher_is_better=True).met
    assert not Target("speed-up", 4.0, 5.0, "{:.1f}x", higher_is_better=True).met


def test_table_rows_say_goal_measurement_verdict_and_limit() -> None:
    table = targets_table(
        [Target("rtf", 0.0612, 0.03, "{:.4f}", limit="bandwidth"), Target("bvh", 20, 5, "{:.1f}x", True)]
    )
    rows = table.splitlines()
    assert rows[2] == "| rtf | <= 0.0300 | 0.0612 | **missed** | bandwidth |"
    assert rows[3] == "| bvh | >= 5.0x | 20.0x | met |  |"
    assert targets_table([]) == "No benchmark with a target ran."


def test_rows_give_the_rounds_range_and_count_a_split_verdict() -> None:
    split = Target("step ratio", 1.48, 1.5, "{:.2f}x", rounds=(1.48, 1.55, 1.44))
    assert split.row() == "| step ratio | <= 1.50x | 1.48x (rounds 1.44x-1.55x) | met, 2 of 3 rounds met |  |"
    missed = Target("rtf", 0.0102, 0.01, "{:.4f}", rounds=(0.0102, 0.0099))
    assert "| 0.0102 (rounds 0.0099-0.0102) | **missed**, 1 of 2 rounds met |" in missed.row()
    edge = Target("rtf", 0.030004, 0.03, "{:.4f}")
    assert "| <= 0.0300 | 0.030004 | **missed** |" in edge.row()
    steady = Target("speed-up", 25.0, 5.0, "{:.1f}x", higher_is_better=True, rounds=(25.0, 21.0))
    assert "| 25.0x (rounds 21.0x-25.0x) | met |" in steady.row()


def test_results_open_with_the_targets_of_every_benchmark(tmp_path, monkeypatch) -> None:
    def fake(name: str, value: float, takes_device: bool) -> types.ModuleType:
        module = types.ModuleType(f"experiments.bench_{name}")
        module.__doc__ = f"Benchmark: {name}."
        if takes_device:
            module.main = lambda device="cpu": BenchReport(
                f"table of {name} on {device}", [Target(name, value, 1.0)]
            )
        else:
            module.main = lambda: BenchReport(f"table of {name}", [Target(name, value, 1.0)])
        return module

    monkeypatch.setitem(sys.modules, "experiments.bench_fast", fake("fast", 0.5, takes_device=False))
    monkeypatch.setitem(sys.modules, "experiments.bench_slow", fake("slow", 2.0, takes_device=True))
    output = tmp_path / "RESULTS.md"
    monkeypatch.setattr(
        sys, "argv", ["run_benchmarks", "fast", "slow", "--device", "cuda", "--output", str(output)]
    )
    run_benchmarks.main()
    text = output.read_text()
    assert text.index("## Targets") < text.index("## fast") < text.index("## slow")
    assert "| fast | <= 1.000 | 0.500 | met |" in text
    assert "| slow | <= 1.000 | 2.000 | **missed** |" in text
    assert "table of slow on cuda" in text and "table of fast\n" in text
    assert "torch threads" in text
    output.write_text(text + "\n## whole_recording (an experiment's own)\n\nits table\n")
    monkeypatch.setattr(sys, "argv", ["run_benchmarks", "fast", "--output", str(output)])
    run_benchmarks.main()
    again = output.read_text()
    assert again.count("## fast") == 1 and "## slow" in again and "table of slow on cuda" in again
    assert again.index("## fast") < again.index("## slow") < again.index("## whole_recording")
    assert "its table" in again


def test_every_benchmark_has_quick_sizes_that_its_main_takes() -> None:
    """`make bench-quick` passes each module's QUICK to its `main`: a key that `main` does not take
    would fail only there, minutes into the run."""
    names = sorted(path.stem for path in Path(run_benchmarks.HERE).glob("bench_*.py"))
    assert len(names) >= 10
    for name in names:
        module = importlib.import_module(f"experiments.{name}")
        parameters = inspect.signature(module.main).parameters
        assert isinstance(module.QUICK, dict), name
        assert set(module.QUICK) <= set(parameters), (name, set(module.QUICK) - set(parameters))
        for key, value in module.QUICK.items():
            default = parameters[key].default
            assert type(value) is type(default) and value != default, (name, key)


def test_a_quick_run_passes_the_quick_sizes_and_writes_its_own_file(tmp_path, monkeypatch) -> None:
    module = types.ModuleType("experiments.bench_sized")
    module.__doc__ = "Benchmark: sized."
    module.QUICK = {"seconds": 2}
    module.main = lambda seconds=60, device="cpu": BenchReport(f"{seconds} s on {device}", [])
    monkeypatch.setitem(sys.modules, "experiments.bench_sized", module)
    monkeypatch.setattr(run_benchmarks, "QUICK_OUTPUT", tmp_path / "quick" / "RESULTS.md")
    monkeypatch.setattr(sys, "argv", ["run_benchmarks", "sized", "--quick"])
    run_benchmarks.main()
    text = (tmp_path / "quick" / "RESULTS.md").read_text()
    assert "quick run (reduced sizes, one round)" in text and "2 s on cpu" in text
    assert "Quick run: `main` with {'seconds': 2}" in text and "verdicts hold at the reduced sizes" in text
    assert "quick run of 1 benchmarks" in text


def test_training_benchmark_times_the_whole_recording_validation() -> None:
    from experiments import bench_train

    seconds, recordings, batch_size = bench_train.validation_seconds("cpu", 0.2)
    assert seconds > 0 and recordings == 8 and batch_size == 16


def small_net():
    from gesture.model.decoder import LSTMDecoder
    from gesture.model.encoder import TransformerEncoder
    from gesture.model.seq2seq import HybridSeq2Seq

    torch.manual_seed(0)
    encoder = TransformerEncoder(6, 16, 1, 2, 8, 8, 32, 0.0)
    decoder = LSTMDecoder(pose_dim=10, encoding_dim=16, pose_embedding_dim=12, hidden_size=48, num_layers=3)
    return HybridSeq2Seq(encoder, decoder, encoder_window=64, encoder_overlap=16).eval()


def test_generation_benchmark_helpers_on_a_small_net() -> None:
    from experiments import bench_generate

    net = small_net()
    audio, start = torch.randn(1, 40, 6), torch.zeros(1, 10)
    assert bench_generate.one_step_error(net, "float32", audio, start) < 1e-6
    assert 1e-4 < bench_generate.one_step_error(net, "int8", audio, start) < 0.05
    cases = bench_generate.decodings(net, "cpu")
    assert sorted(cases) == ["float32", "int8"]
    exact = cases["float32"][0](net.encode(audio), start)
    torch.testing.assert_close(exact, net.generate(audio, start, build_decoding(net)))
    assert bench_generate.relative_rms(exact, exact) == 0


def test_generation_floor_wording_and_bandwidth_probe() -> None:
    """A batch-1 RTF above its floor is split into floor and rest; one at or under it (the
    bandwidth varies between rounds) is said to run at the floor, never a negative rest."""
    from experiments import bench_generate

    assert "the other 0.0100" in bench_generate.above_floor(0.06, 0.05)
    below = bench_generate.above_floor(0.048, 0.05)
    assert "runs at that floor (0.96x of it" in below and "the other" not in below
    product = bench_generate.bandwidth_probe(4 * 1024 * 8, "cpu", 3)()
    assert product.shape == (8,)


def test_training_benchmark_look_ahead_timer_runs_the_look_ahead() -> None:
    from experiments import bench_train
    from gesture.training.curriculum import curriculum_teacher_mask

    net = small_net()
    audio, poses = torch.randn(2, 30, 6), torch.randn(2, 30, 10)
    pattern = curriculum_teacher_mask(30, 4, 3)
    assert bench_train.look_ahead_seconds(net, audio, poses, pattern, LookAheadSteps()) > 0


def test_training_benchmark_naive_baseline_reads_the_pattern_once_and_equals_the_fast_path() -> None:
    """Indexing the pattern tensor per frame would cost a host sync per frame on CUDA, which the
    baseline's time would then include; the baseline computes what the fast path computes."""
    from experiments import bench_train
    from gesture.training.curriculum import curriculum_teacher_mask

    class ReadOnce:
        """A pattern that may be read whole (`tolist`), not frame by frame."""

        def __init__(self, pattern: torch.Tensor) -> None:
            self.pattern = pattern

        def tolist(self) -> list[bool]:
            return self.pattern.tolist()

        def __getitem__(self, index):
            raise AssertionError("the pattern was indexed frame by frame")

    net = small_net().train()
    net.encoder.eval()  # no dropout: the two passes must see the same encoding
    audio, poses = torch.randn(2, 30, 6), torch.randn(2, 30, 10)
    pattern = curriculum_teacher_mask(30, 4, 3)
    naive = bench_train.naive_curriculum_forward(net, audio, poses, ReadOnce(pattern))
    padding = torch.zeros(2, 30, dtype=torch.bool)
    fast = net(audio, poses, padding, pattern[None].expand(2, 30), look_ahead=LookAheadSteps())
    torch.testing.assert_close(naive, fast, atol=1e-5, rtol=1e-4)


def test_profiles_rank_operators_by_host_time_on_cpu_and_by_gpu_time_on_cuda() -> None:
    from types import SimpleNamespace

    from experiments.profiling import operator_table, rank_operators

    events = [
        SimpleNamespace(key="aten::addmm", self_cpu_time_total=100.0, self_device_time_total=9000.0, count=3),
        SimpleNamespace(key="aten::copy_", self_cpu_time_total=300.0, self_device_time_total=1000.0, count=5),
    ]
    on_cpu, on_cuda = rank_operators(events, "CPU"), rank_operators(events, "CUDA")
    assert [op.name for op in on_cpu] == ["aten::copy_", "aten::addmm"]
    assert [op.name for op in on_cuda] == ["aten::addmm", "aten::copy_"]
    assert on_cuda[0].share == 0.9 and on_cuda[0].self_ms == 9.0
    assert operator_table(on_cuda).splitlines()[0] == "| operator | self CUDA (ms) | share | calls |"
    assert "| `aten::copy_` | 0.3 | 75% | 5 |" in operator_table(on_cpu)
