"""Format layer: YAML diagrams as data: the safe loader with locations, the Diagram model, the JSON schema, sweep files and the metrics: section."""
