"""`python -m gesture.data.demo`: the earlier name of `python -m gesture.synthetic` (builds the demo
dataset, settings `key=value`), and the earlier home of the builder that run configs written before
the move name (`data.builder._target_`)."""

from gesture.synthetic.__main__ import main
from gesture.synthetic.dataset import ensure_demo_dataset

__all__ = ["ensure_demo_dataset", "main"]

if __name__ == "__main__":
    main()
