"""Application layer: the command line, the runner behind it, Monte Carlo, the block reference, the live page (fly) and the editor (edit)."""
