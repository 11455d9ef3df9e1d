# The PNG contact sheet of `python -m gesture.render` (`frames`) and of `python -m gesture.generate
# render=true` (`contact_sheet.frames`): this many frames, evenly spaced.
frames: 6
