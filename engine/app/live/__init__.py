"""Live apps: the paced runtime, the local web server and `blockrun fly` (an app layer: the
engine core never imports this package)."""
