"""Plan layer: a Diagram to a Plan: subsystems flattened, shapes and order resolved, the state layout, and the straight-line step code generated from traced blocks."""
