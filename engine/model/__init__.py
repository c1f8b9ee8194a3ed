"""Model layer: what a block is (Block, Port, params), the registry of block types, the structural blocks, the tracer that turns a block's numpy methods into code, and the solver tableaux."""
