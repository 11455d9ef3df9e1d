"""The runner of the curriculum look-ahead's self-fed steps, on the decoder's current weights.

Training's no-grad look-ahead (`gesture.model.seq2seq.HybridSeq2Seq.forward`) steps runs of
self-fed frames one at a time. On CUDA with `cuda_graphs`, `LookAheadSteps` keeps one
`GraphedSteps` for the whole training (graphs recorded once per batch size and run length, at most
`max_graphs` of them, None: no bound), its stepper refreshed in place with the current weights at
every forward; elsewhere every forward gets `EagerSteps` on a new stepper.
"""

from __future__ import annotations

import torch

from gesture.decoding.cuda_graphs import GraphedSteps, check_max_graphs
from gesture.decoding.float_step import FrameStepper, StepDecoder
from gesture.decoding.frame_loop import EagerSteps


class LookAheadSteps:
    """Chooses, per forward, who runs the look-ahead's self-fed steps (see the module docstring);
    `max_graphs` is checked as the setting `max_graphs_setting`."""

    def __init__(
        self, cuda_graphs: bool = True, max_graphs: int | None = None, max_graphs_setting: str = "max_graphs"
    ) -> None:
        self.cuda_graphs = cuda_graphs
        self.max_graphs = check_max_graphs(max_graphs, max_graphs_setting)
        self.graphed: GraphedSteps | None = None

    def runner(self, decoder: StepDecoder, encoding: torch.Tensor) -> EagerSteps | GraphedSteps:
        """The runner for a forward of `decoder` whose encoding is `encoding` (only its device is read)."""
        if not (self.cuda_graphs and encoding.is_cuda):
            return EagerSteps(FrameStepper(decoder))
        if self.graphed is None:
            self.graphed = GraphedSteps(FrameStepper(decoder), max_graphs=self.max_graphs)
        else:
            self.graphed.stepper.refresh(decoder)
        return self.graphed
