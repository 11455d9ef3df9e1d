"""Stick-figure renderings of motion: an MP4 with the speech, and a PNG contact sheet.

`render_video` and `render_contact_sheet` draw a `Motion` (optionally beside natural motion) from the
front, world x to the right and y up, seen from +z, with a camera framing fixed for the whole clip;
the audio is cut or padded to the motion's duration. Outputs are written under a temporary name in
the target folder and renamed into place (docs/generation.md, 'Rendering').

    python -m gesture.render motion=MOTION.bvh [audio=SPEECH.wav] [natural=NATURAL.bvh]
                             [video=OUT.mp4] [sheet=OUT.png] [frames=N] [debug=true]

(the settings of conf/render.yaml).
"""

from __future__ import annotations

import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from imageio_ffmpeg import get_ffmpeg_exe
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from omegaconf import DictConfig

from gesture.cli import command
from gesture.errors import InputError
from gesture.files import atomic_output
from gesture.motion import Motion, joint_positions, read_bvh
from gesture.motion.skeleton import Skeleton


@dataclass(frozen=True)
class RenderStyle:
    """How the figure looks. `size_px`: height (and width per panel) in pixels, even; widths are in
    points; `margin`: fraction of the clip's extent left free around it; `thin_below`: bones under
    these joints (fingers, face) are drawn with `detail_width`; `head`: two joints spanning the
    head, drawn as a circle on that diameter when the skeleton has both."""

    size_px: int = 480
    dpi: int = 100
    body_width: float = 3.0
    detail_width: float = 1.0
    margin: float = 0.08
    generated_color: str = "#1f5fa8"
    natural_color: str = "#4d4d4d"
    thin_below: tuple[str, ...] = ("b_l_wrist", "b_r_wrist", "b_head")
    head: tuple[str, str] = ("b_head", "b_head_null")
    video_crf: int = 23


@dataclass(frozen=True)
class Bones:
    """The segments drawn for a skeleton: `child[k]` joined to `parent[k]`, thin where `thin[k]`;
    `head` the two joints of the head circle's diameter, or None."""

    child: np.ndarray  # (bones,) int, joint indices
    parent: np.ndarray  # (bones,) int
    thin: np.ndarray  # (bones,) bool
    head: tuple[int, int] | None


def skeleton_bones(skeleton: Skeleton, thin_below: Sequence[str], head: Sequence[str]) -> Bones:
    """Every joint-to-parent bone, except those of a root with a single child (a world reference
    node); bones whose parent is one of `thin_below` or lies under one are thin. The head circle
    spans the joints named `head` when the skeleton has them."""
    parents = skeleton.parents
    child_counts = np.bincount([p for p in parents if p >= 0], minlength=skeleton.num_joints)
    detail = np.zeros(skeleton.num_joints, dtype=bool)
    for joint, name in enumerate(skeleton.names):
        detail[joint] = name in thin_below or (parents[joint] >= 0 and detail[parents[joint]])
    drawn = [j for j, p in enumerate(parents) if p >= 0 and not (parents[p] < 0 and child_counts[p] == 1)]
    child = np.array(drawn, dtype=np.int64)
    parent = np.array([parents[j] for j in drawn], dtype=np.int64)
    head_joints = tuple(skeleton.names.index(n) for n in head) if set(head) <= set(skeleton.names) else None
    return Bones(child=child, parent=parent, thin=detail[parent], head=head_joints)


def front_view(motion: Motion) -> np.ndarray:
    """`(frames, joints, 2)` float64 screen coordinates (x right, y up) in file units."""
    if motion.num_frames == 0:
        raise InputError("the motion has no frames to render")
    return joint_positions(motion)[..., :2]


def framing(views: Sequence[np.ndarray], margin: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Square `(xlim, ylim)` holding every joint of every frame of `views` (each `(frames, joints, 2)`)."""
    points = np.concatenate([v.reshape(-1, 2) for v in views])
    low, high = points.min(axis=0), points.max(axis=0)
    centre = (low + high) / 2
    half = max(float((high - low).max()) / 2, 1e-6) * (1 + 2 * margin)
    return (centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half)


class StickFigure:
    """One panel: two line collections (body, details) whose segments change from frame to frame."""

    def __init__(
        self,
        ax: Axes,
        bones: Bones,
        color: str,
        style: RenderStyle,
        limits: tuple[tuple[float, float], tuple[float, float]],
        label: str | None,
    ) -> None:
        self.bones = bones
        self.body = LineCollection([], linewidths=style.body_width, colors=color, capstyle="round")
        self.detail = LineCollection([], linewidths=style.detail_width, colors=color, capstyle="round")
        ax.add_collection(self.body)
        ax.add_collection(self.detail)
        self.head = Circle((0.0, 0.0), 0.0, fill=False, linewidth=style.body_width, edgecolor=color)
        self.head.set_visible(bones.head is not None)
        ax.add_patch(self.head)
        ax.set_xlim(*limits[0])
        ax.set_ylim(*limits[1])
        ax.set_aspect("equal")
        ax.set_axis_off()
        if label:
            ax.text(0.5, 0.97, label, transform=ax.transAxes, ha="center", va="top", fontsize=11, color=color)

    def show(self, view: np.ndarray) -> None:
        """Pose the figure: `view (joints, 2)` screen coordinates of one frame."""
        segments = np.stack([view[self.bones.parent], view[self.bones.child]], axis=1)
        self.body.set_segments(segments[~self.bones.thin])
        self.detail.set_segments(segments[self.bones.thin])
        if self.bones.head is not None:
            ends = view[list(self.bones.head)]
            self.head.set_center(tuple(ends.mean(axis=0)))
            self.head.set_radius(float(np.linalg.norm(ends[1] - ends[0])) / 2)


def _figure(panels: int, style: RenderStyle) -> tuple[Figure, FigureCanvasAgg, list[Axes]]:
    """A white figure of `panels` square axes side by side, `size_px` high."""
    inches = style.size_px / style.dpi
    figure = Figure(figsize=(inches * panels, inches), dpi=style.dpi, facecolor="white")
    canvas = FigureCanvasAgg(figure)
    axes = [figure.add_axes((k / panels, 0.0, 1.0 / panels, 1.0)) for k in range(panels)]
    return figure, canvas, axes


def render_video(
    motion: Motion,
    audio_path: Path | str | None,
    output_mp4: Path | str,
    natural: Motion | None = None,
    style: RenderStyle = RenderStyle(),
) -> Path:
    """Write an H.264 MP4 of `motion` at its own frame rate, `motion.num_frames` frames, with the
    speech of `audio_path` (cut or padded to the motion's duration) when given, and `natural`
    beside it when given (held on its last frame if shorter). Returns the output path."""
    if style.size_px % 2:
        raise ValueError(f"size_px must be even for H.264 video, got {style.size_px}")
    output = Path(output_mp4)
    views = [front_view(motion)] + ([front_view(natural)] if natural is not None else [])
    limits = framing(views, style.margin)
    figure, canvas, axes = _figure(len(views), style)
    labels = ("generated", "natural") if natural is not None else (None,)
    colors = (style.generated_color, style.natural_color)
    figures = [
        StickFigure(ax, skeleton_bones(m.skeleton, style.thin_below, style.head), color, style, limits, label)
        for ax, m, color, label in zip(axes, (motion, natural), colors, labels, strict=False)
    ]
    clock = figure.text(0.01, 0.01, "", fontsize=9, color="#666666")
    width, height = canvas.get_width_height()
    duration = motion.num_frames * motion.frame_time
    with atomic_output(output) as temp:
        command = _ffmpeg_command(width, height, motion.fps, duration, audio_path, style.video_crf, temp)
        with tempfile.TemporaryFile() as log:
            process = subprocess.Popen(command, stdin=subprocess.PIPE, stderr=log)
            try:
                for frame in range(motion.num_frames):
                    for stick, view in zip(figures, views, strict=True):
                        stick.show(view[min(frame, len(view) - 1)])
                    clock.set_text(f"{frame * motion.frame_time:6.2f} s")
                    canvas.draw()
                    process.stdin.write(np.asarray(canvas.buffer_rgba())[..., :3].tobytes())
            except (
                BrokenPipeError
            ):  # ffmpeg stopped early (e.g. unreadable audio): its status and log say why
                pass
            finally:
                process.stdin.close()
                status = process.wait()
            if status != 0:
                log.seek(0)
                reason = log.read().decode(errors="replace").strip().splitlines()[-1:] or [
                    f"exit status {status}"
                ]
                source = f"{audio_path}: " if audio_path is not None else ""
                raise InputError(f"{source}ffmpeg could not write {output}: {reason[0]}")
    return output


def _ffmpeg_command(
    width: int,
    height: int,
    fps: float,
    duration: float,
    audio_path: Path | str | None,
    crf: int,
    output: Path,
) -> list[str]:
    """ffmpeg reading raw RGB frames on stdin (and the audio file), writing H.264 + AAC MP4."""
    command = [get_ffmpeg_exe(), "-nostdin", "-y", "-loglevel", "error"]
    raw = ["-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}", "-framerate", f"{fps:.6f}"]
    command += [*raw, "-i", "-"]
    if audio_path is not None:
        command += ["-i", str(audio_path), "-map", "0:v", "-map", "1:a", "-c:a", "aac", "-af", "apad"]
    command += ["-c:v", "libx264", "-preset", "veryfast", "-crf", str(crf), "-pix_fmt", "yuv420p"]
    return [*command, "-t", f"{duration:.6f}", "-movflags", "+faststart", "-f", "mp4", str(output)]


def render_contact_sheet(
    motion: Motion, output_png: Path | str, frames: int, style: RenderStyle = RenderStyle()
) -> Path:
    """Write a PNG of `frames` evenly spaced frames of `motion` side by side (same framing, time
    above each). Returns the output path; InputError for fewer than 1 frame (a setting)."""
    if frames < 1:
        raise InputError(f"frames must be at least 1, got {frames}")
    output = Path(output_png)
    view = front_view(motion)
    limits = framing([view], style.margin)
    figure, _, axes = _figure(frames, style)
    bones = skeleton_bones(motion.skeleton, style.thin_below, style.head)
    for ax, frame in zip(
        axes, np.linspace(0, motion.num_frames - 1, frames).round().astype(int), strict=True
    ):
        StickFigure(
            ax, bones, style.generated_color, style, limits, f"{frame * motion.frame_time:.2f} s"
        ).show(view[frame])
    with atomic_output(output) as temp:
        figure.savefig(temp, format="png", dpi=style.dpi, facecolor="white")
    return output


def render_files(cfg: DictConfig) -> None:
    """The video and contact sheet of `cfg.motion` as conf/render.yaml describes them."""
    if not isinstance(cfg.frames, int) or isinstance(cfg.frames, bool):
        raise InputError(f"frames={cfg.frames}: the contact sheet needs a whole number of frames")
    motion_path = Path(str(cfg.motion))
    motion = read_bvh(motion_path)
    natural = read_bvh(Path(str(cfg.natural))) if cfg.natural is not None else None
    audio = Path(str(cfg.audio)) if cfg.audio is not None else None
    video_path = Path(str(cfg.video)) if cfg.video is not None else motion_path.with_suffix(".mp4")
    sheet_path = Path(str(cfg.sheet)) if cfg.sheet is not None else motion_path.with_suffix(".png")
    video = render_video(motion, audio, video_path, natural)
    sheet = render_contact_sheet(motion, sheet_path, cfg.frames)
    print(f"wrote {video} and {sheet}")


main = command("render")(render_files)


if __name__ == "__main__":
    main()
