"""The GENEA 2022 objective evaluation: folders of generated and natural motion -> a table of metrics.

`compare.evaluate_folders` loads the folders (`positions`), computes the array metrics (`metrics`),
raw-space FGD (`frechet`) and feature-space FGD (`fgd`, the only module here that needs torch);
`report.write_report` writes the JSON, CSV, Markdown table and plots; `export` writes the positions
evaluated as the organisers' `.npy` files.
"""
