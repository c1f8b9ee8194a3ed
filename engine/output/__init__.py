"""Output layer: recordings, the output folder, plots, ensemble plots of many runs, diagram graphs and progress lines."""
