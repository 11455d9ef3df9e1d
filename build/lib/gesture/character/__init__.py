"""The motion on the user's own character: joint maps for retargeting, and glTF export."""
