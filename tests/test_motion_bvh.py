"""BVH reading and writing: layouts, real files, lossless round trips, and errors that name the line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesture.motion import GENEA_56, BVHError, Motion, format_bvh, parse_bvh, read_bvh, write_bvh

# Line numbers matter below: line 9 is the spine's CHANNELS, lines 19-20 are the two frames.
SMALL = """HIERARCHY
ROOT hips
{
\tOFFSET 1 2 3
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT spine
\t{
\t\tOFFSET 0 10.5 -0.25
\t\tCHANNELS 3 Yrotation Xrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.05
1 2 3 10 20 30 40 50 60
4 5 6 11 21 31 41 51 61
"""


def test_small_file_parses_into_skeleton_and_values() -> None:
    motion = parse_bvh(SMALL)
    skeleton = motion.skeleton
    assert skeleton.names == ("hips", "spine")
    assert skeleton.parents == (-1, 0)
    np.testing.assert_array_equal(skeleton.offsets, [[1, 2, 3], [0, 10.5, -0.25]])
    assert skeleton.channels[1] == ("Yrotation", "Xrotation", "Zrotation")
    assert len(skeleton.end_sites) == 1 and skeleton.end_sites[0].parent == 1
    np.testing.assert_array_equal(skeleton.end_sites[0].offset, [0, 5, 0])
    assert motion.frame_time == 0.05
    np.testing.assert_array_equal(motion.values[1], [4, 5, 6, 11, 21, 31, 41, 51, 61])
    assert motion.values.dtype == np.float64


@pytest.mark.parametrize(
    "variant",
    [
        lambda text: text.replace("\n", "\r\n"),
        lambda text: text.replace("\t", "    "),
        lambda text: text.replace("\t", " \t").replace(" ", "  "),
        lambda text: text.replace("\n", " \n").replace("Frame Time: 0.05", "\nFrame Time:\t0.05") + "\n\n",
        lambda text: text.replace("JOINT spine\n\t{", "JOINT spine {").replace(
            "End Site\n\t\t{", "End Site {"
        ),
    ],
    ids=["crlf", "spaces", "mixed-indent", "blank-lines-and-trailing-space", "brace-on-name-line"],
)
def test_layout_variants_parse_to_the_same_motion(variant) -> None:
    expected = parse_bvh(SMALL)
    motion = parse_bvh(variant(SMALL))
    assert motion.skeleton.names == expected.skeleton.names
    assert motion.skeleton.channels == expected.skeleton.channels
    np.testing.assert_array_equal(motion.skeleton.offsets, expected.skeleton.offsets)
    np.testing.assert_array_equal(motion.values, expected.values)


@pytest.mark.parametrize("precision", [2, 6])
def test_write_then_read_is_lossless_to_the_printed_precision(tmp_path: Path, precision: int) -> None:
    template = parse_bvh(SMALL)
    values = np.random.default_rng(0).uniform(-500, 500, (40, template.skeleton.num_channels))
    motion = Motion(template.skeleton, frame_time=1 / 30, values=values)
    path = tmp_path / "out.bvh"
    write_bvh(motion, path, precision=precision)
    back = read_bvh(path)
    assert np.abs(back.values - values).max() <= 0.5 * 10.0**-precision * (1 + 1e-9)
    np.testing.assert_array_equal(back.skeleton.offsets, template.skeleton.offsets)
    np.testing.assert_array_equal(back.skeleton.end_sites[0].offset, template.skeleton.end_sites[0].offset)
    assert back.skeleton.channels == template.skeleton.channels
    assert back.frame_time == motion.frame_time
    assert format_bvh(back, precision) == path.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bvh"]


def test_failed_write_leaves_the_existing_file_alone(tmp_path: Path) -> None:
    path = tmp_path / "keep.bvh"
    path.write_text(SMALL)
    motion = parse_bvh(SMALL)
    motion.values[1, 4] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        write_bvh(motion, path)
    assert path.read_text() == SMALL
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.bvh"]


def test_write_rejects_bad_precision_and_wrong_width() -> None:
    motion = parse_bvh(SMALL)
    with pytest.raises(ValueError, match="precision"):
        format_bvh(motion, precision=-1)
    with pytest.raises(ValueError, match="9 channels"):
        format_bvh(Motion(motion.skeleton, motion.frame_time, motion.values[:, :8]))


def test_zeggs_file_parses_and_round_trips(shared_data: Path, tmp_path: Path) -> None:
    motion = read_bvh(shared_data / "zeggs_unifiedgesture/067_Speech_2_x_1_0.bvh")
    skeleton = motion.skeleton
    assert skeleton.num_joints == 75 and motion.values.shape == (2065, 228)
    assert motion.fps == pytest.approx(30.0)
    assert skeleton.channels[0] == (
        "Xposition",
        "Yposition",
        "Zposition",
        "Zrotation",
        "Yrotation",
        "Xrotation",
    )
    assert all(channels == ("Zrotation", "Yrotation", "Xrotation") for channels in skeleton.channels[1:])
    assert skeleton.offsets[0, 1] == pytest.approx(87.035881)
    write_bvh(motion, tmp_path / "zeggs.bvh", precision=6)
    back = read_bvh(tmp_path / "zeggs.bvh")
    assert np.abs(back.values - motion.values).max() <= 5e-7
    np.testing.assert_array_equal(back.skeleton.offsets, skeleton.offsets)
    assert back.skeleton.names == skeleton.names and back.skeleton.parents == skeleton.parents


def test_pymo_file_parses_at_120_fps(shared_data: Path) -> None:
    motion = read_bvh(shared_data / "pymo_demo/AV_8Walk_Meredith_HVHA_Rep1.bvh")
    assert motion.skeleton.num_joints == 23 and motion.num_frames == 1064
    assert motion.frame_time == 0.008333
    assert motion.values.shape == (1064, 6 + 22 * 3)


def test_genea_hierarchy_has_83_joints_27_end_sites_and_the_56_selected(shared_data: Path) -> None:
    motion = read_bvh(shared_data / "genea2022_skeleton/genea2022_hierarchy_reconstructed.bvh.txt")
    skeleton = motion.skeleton
    assert skeleton.num_joints == 83 and len(skeleton.end_sites) == 27
    assert motion.values.shape == (0, 83 * 6)
    assert skeleton.names[0] == "body_world"
    assert set(skeleton.channels) == {
        ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
    }
    assert len(GENEA_56) == len(set(GENEA_56)) == 56
    assert set(GENEA_56) <= set(skeleton.names)


def _replace_line(text: str, line: int, new: str | None) -> str:
    lines = text.split("\n")
    if new is None:
        del lines[line - 1]
    else:
        lines[line - 1] = new
    return "\n".join(lines)


BAD_FILES = {
    "no-motion": (SMALL.split("MOTION")[0], r"no MOTION line"),
    "truncated-before-frame-time": (
        SMALL.split("Frame Time")[0],
        r"line 17: the MOTION section ends before 'Frame Time:' \(truncated",
    ),
    "truncated-frame-line": (
        SMALL[: SMALL.index("41 51 61")],
        r"line 20: expected 9 values .*found 6 \(truncated file\?\)",
    ),
    "frames-count-too-high": (
        SMALL.replace("Frames: 2", "Frames: 3"),
        r"line 17: 'Frames: 3' but the MOTION section has 2 frame lines",
    ),
    "frames-count-too-low": (
        SMALL.replace("Frames: 2", "Frames: 1"),
        r"line 17: 'Frames: 1' but .* 2 frame lines",
    ),
    "wrong-value-count": (
        _replace_line(SMALL, 19, "1 2 3 10 20 30 40 50"),
        r"line 19: expected 9 values .*found 8",
    ),
    "non-numeric": (_replace_line(SMALL, 20, "4 5 6 11 abc 31 41 51 61"), r"line 20: 'abc' is not a number"),
    "nan": (_replace_line(SMALL, 19, "1 2 3 10 nan 30 40 50 60"), r"line 19: 'nan' is not a finite number"),
    "glued-numbers": (
        _replace_line(SMALL, 20, "4 5 6 11 21 31 41 51-61 0"),
        r"line 20: '51-61' is not a number",
    ),
    "unknown-channel": (
        SMALL.replace("Yrotation Xrotation Zrotation", "Yrot Xrotation Zrotation"),
        r"line 9: unknown channel name 'Yrot'",
    ),
    "channel-count": (SMALL.replace("CHANNELS 3", "CHANNELS 4"), r"line 9: CHANNELS says 4 but lists 3"),
    "bad-offset": (SMALL.replace("OFFSET 0 10.5 -0.25", "OFFSET 0 x -0.25"), r"line 8: 'x' is not a number"),
    "missing-brace": (
        _replace_line(SMALL, 14, None),
        r"line 15: expected '}' closing joint 'hips' opened at line 3 \(unbalanced braces\)",
    ),
    "extra-brace": (_replace_line(SMALL, 15, "}\n}"), r"line 16: unbalanced braces: '}' closes nothing"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_files_raise_an_error_naming_the_file_and_line(tmp_path: Path, case: str) -> None:
    text, message = BAD_FILES[case]
    path = tmp_path / f"{case}.bvh"
    path.write_text(text)
    with pytest.raises(BVHError, match=message) as caught:
        read_bvh(path)
    assert str(path) in str(caught.value)
    assert isinstance(caught.value, ValueError)
