"""Artefact layouts: one module per artefact kind, each the writer and the reader of that kind
side by side, with units and long names stated (see docs/conventions.md, Artefacts)."""
