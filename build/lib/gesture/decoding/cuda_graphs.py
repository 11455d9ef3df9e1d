"""CUDA-graph runners of the per-frame loop (`gesture.decoding.frame_loop.step_frames`).

`GraphedSteps.run(gates (B, n, 4H), start_pose (B, P), lstm_state) -> (poses (B, n, P), lstm_state)`,
as `frame_loop.EagerSteps`, with the n steps recorded once per (batch size, n) as a CUDA graph and
replayed; the graph reads the stepper's weights in place, so `stepper.refresh(decoder)` keeps it
valid. `GraphedDecoding`: free-running decoding of any length in blocks of a fixed number of steps.
`capture=False` runs the same blocks eagerly, on any device. Graphs are captured in thread-local mode
(docs/internals.md, 'CUDA graphs'). A capture or replay that fails logs one warning naming the first
error and steps without graphs from then on (same results); an error that leaves the CUDA context
unusable (`CONTEXT_FATAL_CUDA_ERRORS`) is raised again, with a note. At most `max_graphs` blocks are
kept; other shapes step without graphs.
"""

from __future__ import annotations

import contextlib
import logging

import torch

from gesture.decoding.float_step import FrameStepper
from gesture.decoding.frame_loop import step_frames
from gesture.decoding.lstm_state import LSTMState, to_lstm_state, to_step_state
from gesture.errors import InputError

log = logging.getLogger(__name__)

WARM_UP_RUNS = 2
"""Eager runs on a side stream before a capture, as PyTorch asks (lazy initialisations happen there)."""
CONTEXT_FATAL_CUDA_ERRORS = frozenset({700, 702, 710, 714, 715, 716, 717, 718, 719})
"""`cudaError_t` codes after which every later CUDA call of the process fails (the CUDA runtime's
illegal address, launch timeout, device-side assert, hardware stack error, illegal instruction,
misaligned address, invalid address space, invalid PC and launch failure)."""


def check_max_graphs(max_graphs: int | None, setting: str = "max_graphs") -> int | None:
    """`max_graphs` if it is None (no bound) or >= 0; InputError naming `setting` otherwise."""
    if max_graphs is not None and max_graphs < 0:
        raise InputError(f"{setting} must be >= 0 or null (no bound), got {max_graphs}")
    return max_graphs


class StepBlock:
    """Static tensors for `frames` steps of batch `batch` and their recorded (or eager) run.

    `gates (B, frames, 4H)`, the carried `pose (B, P)`, `hidden`/`cell (layers, B, H)` and the
    block's `poses (B, frames, P)`; a run reads the first three and writes the last three, so
    consecutive runs continue from each other unless `load` sets a new pose and state.
    """

    def __init__(
        self, stepper: FrameStepper, batch: int, frames: int, like: torch.Tensor, capture: bool
    ) -> None:
        self.stepper = stepper
        self.frames = frames
        self.gates = like.new_zeros(batch, frames, 4 * stepper.hidden_size)
        self.pose = like.new_zeros(batch, stepper.pose_dim)
        self.hidden = like.new_zeros(stepper.num_layers, batch, stepper.hidden_size)
        self.cell = torch.zeros_like(self.hidden)
        self.poses = like.new_zeros(batch, frames, stepper.pose_dim)
        self.graph = self._record() if capture else None

    def _steps(self) -> None:
        """`frames` steps from the carried pose and state over the static gates; the last pose and
        state are carried on."""
        pose, state = step_frames(
            self.stepper, self.gates, self.pose, to_step_state((self.hidden, self.cell)), self.poses
        )
        hidden, cell = to_lstm_state(state)
        self.pose.copy_(pose)
        self.hidden.copy_(hidden)
        self.cell.copy_(cell)

    def _record(self) -> torch.cuda.CUDAGraph:
        """Record `_steps` as a CUDA graph on the static tensors' device, after warm-up runs on a
        side stream of that device, which then serves as the capture stream. Raises what a failed
        capture raises (RuntimeError)."""
        device = self.gates.device
        with torch.cuda.device(device):
            side = torch.cuda.Stream(device=device)
            side.wait_stream(torch.cuda.current_stream(device))
            with torch.cuda.stream(side):
                for _ in range(WARM_UP_RUNS):
                    self._steps()
            torch.cuda.current_stream(device).wait_stream(side)
            graph = torch.cuda.CUDAGraph()
            # torch.cuda.graph's exit ends the capture before it restores the current stream, with
            # no `finally`: this outer context gives the current stream back however the capture ends.
            with torch.cuda.stream(side):
                self._capture(graph, side)
        return graph

    def _capture(self, graph: torch.cuda.CUDAGraph, stream: torch.cuda.Stream) -> None:
        """Record `_steps` into `graph` on `stream`. If the steps raise during the capture, the
        capture's end raises too (about the invalidated capture): that second error is dropped and
        the first one raised."""
        capture = torch.cuda.graph(graph, stream=stream, capture_error_mode="thread_local")
        capture.__enter__()
        try:
            self._steps()
        except BaseException as error:
            with contextlib.suppress(RuntimeError):
                capture.__exit__(type(error), error, error.__traceback__)
            raise
        capture.__exit__(None, None, None)

    def load(
        self, gates: torch.Tensor, pose: torch.Tensor | None = None, state: LSTMState | None = None
    ) -> None:
        """Set the gates `(B, n <= frames, 4H)` (zeros past n) and, when given, the pose fed to the
        first step and the state before it (else the run continues from the last one)."""
        self.gates[:, : gates.shape[1]].copy_(gates)
        self.gates[:, gates.shape[1] :].zero_()
        if pose is not None:
            self.pose.copy_(pose)
        if state is not None:
            self.hidden.copy_(state[0])
            self.cell.copy_(state[1])

    def run(self) -> torch.Tensor:
        """Run the block; its static poses `(B, frames, P)` (valid until the next run). A failed
        replay raises (RuntimeError) before any static tensor changed."""
        if self.graph is None:
            self._steps()
        else:
            # A replay launches on the current stream of the current device: make it the graph's.
            with torch.cuda.device(self.gates.device):
                self.graph.replay()
        return self.poses


class GraphedSteps:
    """n frame steps as one replay of a CUDA graph recorded per `(batch, n)` (see the module
    docstring); `max_graphs` bounds the recorded blocks (None: one per shape, unbounded)."""

    def __init__(self, stepper: FrameStepper, capture: bool = True, max_graphs: int | None = None) -> None:
        self.stepper = stepper
        self.capture = capture
        self.max_graphs = check_max_graphs(max_graphs)
        self.blocks: dict[tuple[int, int], StepBlock] = {}
        self._said_full = False

    def block(self, batch: int, frames: int, like: torch.Tensor) -> StepBlock:
        """The block of `frames` steps at batch `batch` (recorded on first use; `like` gives its
        device and dtype). Past `max_graphs` blocks, a new block each call that steps without a graph."""
        key = (batch, frames)
        if key in self.blocks:
            return self.blocks[key]
        if self.max_graphs is not None and len(self.blocks) >= self.max_graphs:
            if not self._said_full:
                self._said_full = True
                log.info(
                    "CUDA graph cache full (%d blocks of (batch, frames)); other shapes step without graphs",
                    self.max_graphs,
                )
            return StepBlock(self.stepper, batch, frames, like, capture=False)
        try:
            block = StepBlock(self.stepper, batch, frames, like, self.capture)
        except RuntimeError as error:
            self._fall_back(f"recording {frames} decoder steps at batch {batch} as a CUDA graph", error)
            block = StepBlock(self.stepper, batch, frames, like, capture=False)
        self.blocks[key] = block
        return block

    def run_block(self, block: StepBlock) -> torch.Tensor:
        """`block.run()`, replayed if it holds a graph; if the replay fails, every block steps
        without graphs from then on, this one at once."""
        if block.graph is None:
            return block.run()
        try:
            return block.run()
        except RuntimeError as error:
            self._fall_back(f"replaying the CUDA graph of {block.frames} decoder steps", error)
            return block.run()

    def _fall_back(self, what: str, error: RuntimeError) -> None:
        """Step without graphs from now on (no new captures, recorded graphs dropped); one warning.
        Raises `error` again, with a note, if it left the CUDA context unusable."""
        code = getattr(error, "error_code", None)  # torch.AcceleratorError's cudaError_t
        if code in CONTEXT_FATAL_CUDA_ERRORS:
            error.add_note(
                f"{what} failed with CUDA error {code}, which leaves this process's CUDA context "
                "unusable (the failing kernel may be any earlier one): stepping without graphs cannot "
                "recover. CUDA_LAUNCH_BLOCKING=1 finds the kernel; model.cuda_graph_look_ahead=false "
                "and cuda_graph_frames=0 run without CUDA graphs."
            )
            raise error
        self.capture = False
        for block in self.blocks.values():
            block.graph = None
        log.warning(
            "%s failed (%s); falling back to plain stepping without CUDA graphs from now on (same "
            "results, slower; cuda_graph_frames=0 or model.cuda_graph_look_ahead=false skip the attempt)",
            what,
            " ".join(str(error).split())[:300],
        )

    def run(
        self, gates: torch.Tensor, start_pose: torch.Tensor, state: LSTMState
    ) -> tuple[torch.Tensor, LSTMState]:
        """As `EagerSteps.run` (the results are copies, not the block's static tensors)."""
        block = self.block(gates.shape[0], gates.shape[1], gates)
        block.load(gates, start_pose, state)
        poses = self.run_block(block).clone()
        return poses, (block.hidden.clone(), block.cell.clone())


class GraphedDecoding:
    """Autoregressive decoding in blocks of `frames` steps, each block one replay of a CUDA graph.

    Per batch size, one `StepBlock` of `frames` steps carries the pose and LSTM state from block
    to block; a last, partial block runs on zero gates past the input's end and its extra poses are
    dropped. `capture=False` runs the same blocks eagerly (any device). A failed capture or replay
    falls back to plain stepping (`GraphedSteps`). One block per batch size: the cache is unbounded.
    ValueError for `frames < 1`.
    """

    def __init__(self, stepper: FrameStepper, frames: int, capture: bool = True) -> None:
        if frames < 1:
            raise ValueError(f"cuda_graph_frames (frames per CUDA graph) must be at least 1, got {frames}")
        self.stepper = stepper
        self.frames = frames
        self.steps = GraphedSteps(stepper, capture)

    @torch.no_grad()
    def decode(self, encoding: torch.Tensor, start_pose: torch.Tensor) -> torch.Tensor:
        """`encoding (B, T, model_dim)`, `start_pose (B, pose_dim)` -> poses `(B, T, pose_dim)`."""
        batch, length = encoding.shape[:2]
        block = self.steps.block(batch, self.frames, encoding)
        poses = encoding.new_empty(batch, length, self.stepper.pose_dim)
        for start in range(0, length, self.frames):
            gates = self.stepper.encoder_gates(encoding[:, start : start + self.frames])
            if start == 0:
                block.load(gates, start_pose, to_lstm_state(self.stepper.initial_state(batch, encoding)))
            else:
                block.load(gates)
            poses[:, start : start + gates.shape[1]] = self.steps.run_block(block)[:, : gates.shape[1]]
        return poses
