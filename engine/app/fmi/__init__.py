"""FMI export: the variables of a plan, modelDescription.xml and the C wrapper (see engine/app/export.py)."""
