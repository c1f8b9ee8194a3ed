"""Base layer: errors with locations, resource limits, the name rule, safe text reads, the restricted expression language and units. Imports nothing else of the engine."""
