"""Word-level transcripts in the formats of the field, read into timed words (`Word`).

`read_transcript` picks the reader by the file's suffix and content:

- **Praat TextGrid** (BEAT, the Montreal Forced Aligner; `.TextGrid`, or text that starts with
  `File type = "ooTextFile"`), long or short text form, through praatio (`textgrid`).
- **JSON**: Gentle aligner output (`{"words": [{"word", "start", "end", "case"}, ...]}`) or Google
  speech JSON (GENEA 2020: `[{"alternatives": [{"words": [{"start_time": "0.400s", ...}]}]}]`,
  or the same list under `"results"`), told apart by their shape (`speech_json`).
- **Delimited text** (GENEA 2022/2023 `tsv/NAME.tsv`): `start<TAB>end<TAB>word` rows, or space
  separated, no header (`delimited`).

A cell holding several words becomes several words that divide its time evenly, and float noise
such as 1.9000000000000001 is rounded away (`words`). Every error is an `InputError` naming the file.
"""

from gesture.data.transcripts.reader import read_transcript
from gesture.data.transcripts.words import Word, check_transcript_fits

__all__ = ["Word", "check_transcript_fits", "read_transcript"]
