"""Running n consecutive decoder frame steps, each fed the pose the previous one predicted.

Both runners take the n frames' encoder gates, the pose fed to the first step and the LSTM state
before it, and return the n predicted poses and the state after the last step:
- `EagerSteps`: one `stepper.step` call per frame.
- `GraphedSteps`: on CUDA, the n steps recorded once as a CUDA graph (per batch size and n) and
  replayed, so that a frame costs no Python or kernel-launch overhead. The graph reads the
  stepper's weight tensors in place: after the weights change, `stepper.refresh(decoder)` updates
  them and the recorded graph stays valid. `capture=False` runs the same static-tensor block
  eagerly (any device); tests check it against `EagerSteps` on CPU.
"""

from __future__ import annotations

import torch

from gesture.model.decoder import LSTMState
from gesture.model.stepper import FrameStepper, to_lstm_state, to_step_state


class EagerSteps:
    """n frame steps, one `stepper.step` call each."""

    def __init__(self, stepper: FrameStepper) -> None:
        self.stepper = stepper

    def run(
        self, gates: torch.Tensor, start_pose: torch.Tensor, state: LSTMState
    ) -> tuple[torch.Tensor, LSTMState]:
        """`gates (B, n, 4H)` (`stepper.encoder_gates`), `start_pose (B, P)`, `state` before the
        first step -> poses `(B, n, P)` and the state after the last step."""
        poses = gates.new_empty(gates.shape[0], gates.shape[1], self.stepper.pose_dim)
        pose, step_state = start_pose, to_step_state(state)
        for offset in range(gates.shape[1]):
            pose, step_state = self.stepper.step(pose, gates[:, offset], step_state)
            poses[:, offset] = pose
        return poses, to_lstm_state(step_state)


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
        pose, state = self.pose, to_step_state((self.hidden, self.cell))
        for offset in range(self.frames):
            pose, state = self.stepper.step(pose, self.gates[:, offset], state)
            self.poses[:, offset] = pose
        hidden, cell = to_lstm_state(state)
        self.pose.copy_(pose)
        self.hidden.copy_(hidden)
        self.cell.copy_(cell)

    def _record(self) -> torch.cuda.CUDAGraph:
        """Record `_steps` as a CUDA graph, after warm-up runs on a side stream (as PyTorch asks)."""
        try:
            side = torch.cuda.Stream()
            side.wait_stream(torch.cuda.current_stream())
            with torch.cuda.stream(side):
                for _ in range(2):
                    self._steps()
            torch.cuda.current_stream().wait_stream(side)
            graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(graph):
                self._steps()
        except RuntimeError as error:
            raise RuntimeError(
                f"step_runners.py: recording {self.frames} decoder steps as a CUDA graph failed ({error}); "
                "step without graphs: cuda_graph_frames=0 (generation) or model.cuda_graph_look_ahead=false (training)"
            ) from error
        return graph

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
        """Run the block; its static poses `(B, frames, P)` (valid until the next run)."""
        if self.graph is None:
            self._steps()
        else:
            self.graph.replay()
        return self.poses


class GraphedSteps:
    """n frame steps as one replay of a CUDA graph recorded per `(batch, n)` (see the module docstring)."""

    def __init__(self, stepper: FrameStepper, capture: bool = True) -> None:
        self.stepper = stepper
        self.capture = capture
        self.blocks: dict[tuple[int, int], StepBlock] = {}

    def block(self, batch: int, frames: int, like: torch.Tensor) -> StepBlock:
        """The block of `frames` steps at batch `batch` (recorded on first use; `like` gives its
        device and dtype)."""
        key = (batch, frames)
        if key not in self.blocks:
            self.blocks[key] = StepBlock(self.stepper, batch, frames, like, self.capture)
        return self.blocks[key]

    def run(
        self, gates: torch.Tensor, start_pose: torch.Tensor, state: LSTMState
    ) -> tuple[torch.Tensor, LSTMState]:
        """As `EagerSteps.run` (the results are copies, not the block's static tensors)."""
        block = self.block(gates.shape[0], gates.shape[1], gates)
        block.load(gates, start_pose, state)
        poses = block.run().clone()
        return poses, (block.hidden.clone(), block.cell.clone())
