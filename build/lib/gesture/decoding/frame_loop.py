"""The per-frame loop: each decoder step fed the pose the previous step predicted.

`step_frames` is the loop itself, the one every decoding runs: `decode` (free-running over any
length), `EagerSteps` (a run of the curriculum look-ahead's self-fed frames) and the CUDA-graph
blocks of `gesture.decoding.cuda_graphs`, which record it.
"""

from __future__ import annotations

import torch

from gesture.decoding.float_step import FrameStepper
from gesture.decoding.lstm_state import LSTMState, StepState, to_lstm_state, to_step_state


def step_frames(
    stepper: FrameStepper, gates: torch.Tensor, pose: torch.Tensor, state: StepState, poses: torch.Tensor
) -> tuple[torch.Tensor, StepState]:
    """n frame steps: `gates (B, n, 4H)` (`stepper.encoder_gates`), the pose fed to the first
    step `(B, P)` and the state before it; each step's pose is written into `poses (B, n, P)`.
    Returns the last step's pose and the state after it."""
    for offset in range(gates.shape[1]):
        pose, state = stepper.step(pose, gates[:, offset], state)
        poses[:, offset] = pose
    return pose, state


@torch.no_grad()
def decode(
    stepper: FrameStepper, encoding: torch.Tensor, start_pose: torch.Tensor, chunk_frames: int = 256
) -> torch.Tensor:
    """Free-running decoding: `encoding (B, T, model_dim)`, `start_pose (B, pose_dim)` -> poses
    `(B, T, pose_dim)`, one decoder state through all T frames. The encoder's share of the first
    layer's gates is computed `chunk_frames` frames at a time, so memory stays bounded on long inputs."""
    state = stepper.initial_state(encoding.shape[0], encoding)
    poses = encoding.new_empty(encoding.shape[0], encoding.shape[1], stepper.pose_dim)
    pose = start_pose
    for chunk in range(0, encoding.shape[1], chunk_frames):
        gates = stepper.encoder_gates(encoding[:, chunk : chunk + chunk_frames])
        pose, state = step_frames(stepper, gates, pose, state, poses[:, chunk : chunk + gates.shape[1]])
    return poses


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
        _, step_state = step_frames(self.stepper, gates, start_pose, to_step_state(state), poses)
        return poses, to_lstm_state(step_state)
