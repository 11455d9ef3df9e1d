"""`python -m gesture.data.demo`: the earlier name of `python -m gesture.synthetic` (builds the demo
dataset), kept so that commands written for it keep working."""

from gesture.synthetic.__main__ import main

if __name__ == "__main__":
    main()
